#pragma once
// Test helper: the rows of a query as text columns (NULL → nullopt), through storage::Statement.
#include <functional>
#include <optional>
#include <string>
#include <vector>

#include "rig/storage/statement.hpp"
#include "rig/storage/store.hpp"

namespace rig::test {

using TextRow = std::vector<std::optional<std::string>>;

inline void query(storage::Db& db, const std::string& sql, const std::function<void(const TextRow&)>& row) {
  storage::Statement q(db, sql);
  TextRow cols;
  while (q.step()) {
    cols.assign(static_cast<std::size_t>(q.columns()), std::nullopt);
    for (int i = 0; i < q.columns(); ++i)
      if (!q.is_null(i)) cols[static_cast<std::size_t>(i)] = q.text(i);
    row(cols);
  }
}

}  // namespace rig::test

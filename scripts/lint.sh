#!/usr/bin/env bash
# The checks CI runs before the tests (.ci/run): rustfmt's layout (rustfmt.toml), clippy with every
# warning an error over every target (library, binary, tests, benches, examples), and every
# relative link and anchor of README.md and docs/*.md (scripts/check-links.py).
# Fix with `cargo fmt` and by reading clippy's suggestion; a lint that is wrong for this code is
# allowed where it is wrong, with the reason beside it (Cargo.toml [lints.clippy] for the crate).
set -euo pipefail
cd "$(dirname "$0")/.."
for tool in fmt clippy; do
  cargo "$tool" --version >/dev/null 2>&1 || { echo "lint: cargo $tool is missing (rustup component add ${tool/fmt/rustfmt})" >&2; exit 1; }
done
cargo fmt --check
cargo clippy --release --all-targets --quiet -- -D warnings
python3 scripts/check-links.py

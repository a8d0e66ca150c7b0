#!/usr/bin/env bash
# Lists the dependencies whose features differ between the three builds a
# newcomer runs: `cargo run --release` (the CLI), `cargo test --workspace
# --release` (everything, dev-dependencies included) and `pip install
# ./python` (the Python package). A crate with other features is compiled
# again, and so is everything above it, the core included. Prints nothing
# under either heading when crates/swarmflow-hack/Cargo.toml is complete;
# exits 1 otherwise.
set -euo pipefail
cd "$(dirname "$0")/.."
tree() { cargo tree "$@" -f "{p} [{f}]" --prefix none | grep -v "(\*)" | sort -u; }
all=$(tree --workspace -e normal,build,dev)
cli=$(tree -p swarmflow-cli -e normal,build)
python=$(tree -p swarmflow-python -e normal,build)
a=$(comm -13 <(echo "$all") <(echo "$cli"))
b=$(comm -13 <(echo "$all") <(echo "$python"))
echo "cargo run: features not as in the workspace's build:"
[ -n "$a" ] && echo "$a"
echo "pip install ./python: features not as in the workspace's build:"
[ -n "$b" ] && echo "$b"
[ -z "$a" ] && [ -z "$b" ]

#!/usr/bin/env bash
# The whole test suite, as the README gives it: set up the Rerun reader that the
# recording tests use (rerun-sdk of the crate's version, in .venv-rerun/), then run
# every unit, integration and CLI test in release mode (the profile that
# `cargo run --release` builds, so the two share one build).
#
# `cargo test --release` alone skips the recording tests when the reader is missing;
# here it is installed, and RELAYNET_TEST_READER=required makes a missing reader fail
# them instead.
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/ci-setup.sh
export RELAYNET_TEST_READER=required
exec cargo test --release "$@"

#!/usr/bin/env bash
# Runs the KDL comparison tests with Debian's python (python3-pykdl lives there). Installs
# nothing: CI installs python3-pykdl and python3-pytest, and builds rexy first (REXY_BIN
# names the binary, default target/debug/rexy).
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/../.."
exec /usr/bin/python3 -m pytest -q -p no:cacheprovider tests/kdl "$@"

#!/usr/bin/env bash
# The test suite.
source "$(dirname "$0")/venv.sh"
cd "$root"
exec python -m pytest "$@"

#!/usr/bin/env bash
# The test command: install what the tests need, then run the whole suite.
# Browser tests drive Debian's Chromium (/usr/bin/chromium); playwright's own browser download
# does not work offline, so it is never used.
set -euo pipefail
cd "$(dirname "$0")/.."

if [ ! -x /usr/bin/chromium ]; then
  echo "installing Debian's chromium for the browser tests"
  SUDO=""; [ "$(id -u)" -eq 0 ] || SUDO="sudo"
  $SUDO apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq chromium >/dev/null
fi

python3 -m pip install -q --disable-pip-version-check -e ".[test]"

# numba keeps compiled kernels beside the sources; make sure that folder is writable
export NUMBA_CACHE_DIR="${NUMBA_CACHE_DIR:-$PWD/.numba_cache}"

python3 -m pytest "$@"

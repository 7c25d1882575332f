#!/usr/bin/env bash
# Sets up a virtual environment in .venv with hyon installed.
#   scripts/setup.sh          the application
#   scripts/setup.sh --test   plus the test tools, the robots extra and (as root, through apt)
#                             Chromium and Graphviz for the browser and diagram tests
set -euo pipefail
cd "$(dirname "$0")/.."
extras=""
if [ "${1:-}" = "--test" ]; then
  extras="[test,robots]"
  if ! command -v chromium >/dev/null 2>&1 || ! command -v dot >/dev/null 2>&1; then
    if [ "$(id -u)" = "0" ] && command -v apt-get >/dev/null 2>&1; then
      apt-get update -qq
      DEBIAN_FRONTEND=noninteractive apt-get install -y -qq chromium graphviz >/dev/null
    else
      echo "setup: chromium/graphviz missing and not root: the browser tests will skip" >&2
    fi
  fi
fi
[ -x .venv/bin/python ] || python3 -m venv .venv
.venv/bin/python -m pip install -q --disable-pip-version-check -e ".${extras}"

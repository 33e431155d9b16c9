#!/usr/bin/env sh
# The headless browser of the explorer's browser test (tests/test_explore_browser.py):
# Debian's chromium and its chromedriver, installed from the distribution when missing
# (nothing downloads a browser build of its own). Called by `make test` (target browser).
set -e
if command -v chromium >/dev/null 2>&1 && command -v chromedriver >/dev/null 2>&1; then
    exit 0
fi
if ! command -v apt-get >/dev/null 2>&1; then
    echo "ensure_chromium: chromium or chromedriver missing and no apt-get here; install a" \
         "chromium and its chromedriver (the browser test is then skipped)" >&2
    exit 0
fi
SUDO=""
[ "$(id -u)" -eq 0 ] || SUDO="sudo"
echo "ensure_chromium: installing Debian's chromium and chromium-driver" >&2
$SUDO apt-get update -qq
DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq --no-install-recommends chromium chromium-driver

#!/usr/bin/env bash
# What the browser tests of `ggflow view` need, installed by the project itself: Debian's
# chromium and chromium-driver (apt, when missing) and the npm packages pinned in
# package-lock.json (playwright-core, three, esbuild). Safe to run again; prints what it skips.
set -euo pipefail
cd "$(dirname "$0")"
if [ ! -x /usr/bin/chromium ]; then
    if command -v apt-get >/dev/null; then
        sudo=""
        [ "$(id -u)" = 0 ] || sudo="sudo"
        $sudo apt-get update -qq
        DEBIAN_FRONTEND=noninteractive $sudo apt-get install -y -qq chromium chromium-driver >/dev/null
    else
        echo "setup-browser: no apt-get; install Chromium yourself for the browser tests" >&2
    fi
fi
if command -v npm >/dev/null; then
    [ -d node_modules/playwright-core ] || npm ci --no-audit --no-fund --loglevel=error
else
    echo "setup-browser: no npm; the browser tests will be skipped" >&2
fi

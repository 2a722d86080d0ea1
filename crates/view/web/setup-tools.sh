#!/usr/bin/env bash
# What `ggflow render` and the tests of `ggflow view`, `plot` and `render` need, installed by the
# project itself: Debian's chromium, chromium-driver and ffmpeg (apt, when missing) and the npm
# packages pinned in package-lock.json (playwright-core, three, esbuild). Safe to run again. What
# it cannot install it says, and goes on: those tests then skip and say why.
set -uo pipefail
cd "$(dirname "$0")"
if [ ! -x /usr/bin/chromium ] || ! command -v ffmpeg >/dev/null; then
    if command -v apt-get >/dev/null; then
        sudo=""
        [ "$(id -u)" = 0 ] || sudo="sudo"
        { $sudo apt-get update -qq && DEBIAN_FRONTEND=noninteractive $sudo apt-get install -y -qq chromium chromium-driver ffmpeg >/dev/null; } ||
            echo "setup-tools: apt-get could not install chromium, chromium-driver and ffmpeg" >&2
    else
        echo "setup-tools: no apt-get; install Chromium and ffmpeg yourself for the browser and video tests" >&2
    fi
fi
if command -v npm >/dev/null; then
    [ -d node_modules/playwright-core ] || npm ci --no-audit --no-fund --loglevel=error ||
        echo "setup-tools: npm ci failed; the browser tests will be skipped" >&2
else
    echo "setup-tools: no npm; the browser tests will be skipped" >&2
fi
exit 0

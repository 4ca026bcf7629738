#!/usr/bin/env bash
# Installs Debian's Chromium for the browser tests when it is missing and we can (root + apt).
# Where we cannot, the browser tests skip with a message saying how to enable them.
set -u
if command -v chromium >/dev/null 2>&1 || [ -x /usr/bin/chromium ]; then
  exit 0
fi
if [ "$(id -u)" = "0" ] && command -v apt-get >/dev/null 2>&1; then
  echo "installing Debian's chromium for the browser tests (apt-get)..."
  if apt-get update -qq >/dev/null 2>&1 && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq chromium >/dev/null 2>&1; then
    echo "chromium installed: $(chromium --version 2>/dev/null)"
    exit 0
  fi
  echo "warning: apt-get could not install chromium; browser tests will be skipped" >&2
  exit 0
fi
echo "note: chromium is missing and this user cannot apt-get it; browser tests will be skipped." >&2
echo "      enable them with: sudo apt-get install chromium" >&2
exit 0

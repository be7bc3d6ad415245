#!/usr/bin/env bash
# Debian packages the tests use for real parts: an X server with two virtual monitors
# (Xvfb, xrandr, Mesa's software OpenGL), screenshots, and edid-decode as an oracle.
# Installs only what is missing; needs root (or sudo) and apt-get.
set -euo pipefail
PACKAGES=(xvfb x11-xserver-utils x11-apps xauth edid-decode libx11-6 libxrandr2 libxtst6 libgl1 libglx-mesa0 libgl1-mesa-dri libegl1 libusb-1.0-0)
missing=()
for package in "${PACKAGES[@]}"; do
    dpkg-query -W -f='${Status}' "$package" 2>/dev/null | grep -q "install ok installed" || missing+=("$package")
done
if [ ${#missing[@]} -eq 0 ]; then
    exit 0
fi
if ! command -v apt-get >/dev/null; then
    echo "install-system-packages: no apt-get; install these yourself: ${missing[*]}" >&2
    exit 0
fi
SUDO=""
if [ "$(id -u)" != "0" ]; then
    if command -v sudo >/dev/null; then SUDO="sudo"; else
        echo "install-system-packages: not root and no sudo; install: ${missing[*]}" >&2
        exit 0
    fi
fi
echo "installing Debian packages: ${missing[*]}"
$SUDO apt-get update -qq
DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null

#!/usr/bin/env bash
# Debian packages the tests use for real parts: an X server with two virtual monitors
# (Xvfb, xrandr, Mesa's software OpenGL), screenshots, and edid-decode as an oracle.
# Installs only what is missing; needs root (or sudo) and apt-get.
#
# When a package cannot be installed: under CI=true this fails (exit 1), so CI cannot go
# green with the tests that need it skipped; elsewhere it warns and exits 0, and those tests
# skip saying which package they need.
set -euo pipefail
PACKAGES=(xvfb x11-xserver-utils x11-apps xauth edid-decode libx11-6 libxrandr2 libxtst6 libgl1 libglx-mesa0 libgl1-mesa-dri libegl1 libusb-1.0-0 pulseaudio pulseaudio-utils libasound2-plugins libportaudio2)

in_ci() {
    case "${CI:-}" in
        true | TRUE | True | 1 | yes) return 0 ;;
        *) return 1 ;;
    esac
}

give_up() {
    if in_ci; then
        echo "install-system-packages: error: $* (CI=true: failing)" >&2
        exit 1
    fi
    echo "install-system-packages: warning: $*; the tests that need them will skip" >&2
    exit 0
}

missing_packages() {
    local package
    for package in "${PACKAGES[@]}"; do
        if ! dpkg-query -W -f='${Status}' "$package" 2>/dev/null | grep -q "install ok installed"; then
            echo "$package"
        fi
    done
}

mapfile -t missing < <(missing_packages)
if [ ${#missing[@]} -eq 0 ]; then
    exit 0
fi
if ! command -v apt-get >/dev/null || ! command -v dpkg-query >/dev/null; then
    give_up "no apt-get/dpkg here; install these yourself: ${missing[*]}"
fi
SUDO=""
if [ "$(id -u)" != "0" ]; then
    if command -v sudo >/dev/null; then SUDO="sudo"; else
        give_up "not root and no sudo; install: ${missing[*]}"
    fi
fi
echo "installing Debian packages: ${missing[*]}"
if ! $SUDO apt-get update -qq; then
    give_up "apt-get update failed; could not install: ${missing[*]}"
fi
if ! DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null; then
    give_up "apt-get install failed for: ${missing[*]}"
fi
mapfile -t still_missing < <(missing_packages)
if [ ${#still_missing[@]} -ne 0 ]; then
    give_up "still not installed after apt-get: ${still_missing[*]}"
fi

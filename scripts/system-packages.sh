#!/usr/bin/env bash
# System libraries: open3d needs libusb/libGL/libgomp; SAPIEN renders on a CPU
# through Mesa's lavapipe, which needs Mesa >= 23 (bookworm-backports on Debian 12);
# torch.compile (set_execution(..., compiled=True)) builds C++ at run time with g++ and Python's headers.
set -euo pipefail
command -v apt-get >/dev/null || { echo "no apt-get: install libusb-1.0, libGL, libgomp, a Vulkan driver (and g++ for torch.compile) by hand" >&2; exit 0; }
sudo=""; [ "$(id -u)" = 0 ] || sudo="sudo"

missing=()
for p in libusb-1.0-0 libgl1 libgomp1 libegl1 g++ python3-dev; do
    dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done

codename=$(. /etc/os-release && echo "${VERSION_CODENAME:-}")
need_backports=0
if [ "$codename" = bookworm ]; then
    v=$(dpkg-query -W -f='${Version}' mesa-vulkan-drivers 2>/dev/null || true)
    case "$v" in 2[3-9].*|[3-9]*) ;; *) need_backports=1 ;; esac
else
    for p in mesa-vulkan-drivers libvulkan1; do
        dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
    done
fi
[ ${#missing[@]} -eq 0 ] && [ $need_backports = 0 ] && exit 0

if [ $need_backports = 1 ] && [ ! -f /etc/apt/sources.list.d/backports.sources ]; then
    src=/etc/apt/sources.list.d/debian.sources
    uris=$(awk '/^URIs:/{print $2; exit}' "$src")
    key=$(awk '/^Signed-By:/{print $2; exit}' "$src")
    printf 'Types: deb\nURIs: %s\nSuites: bookworm-backports\nComponents: main\nSigned-By: %s\n' \
        "${uris:-http://deb.debian.org/debian}" "${key:-/usr/share/keyrings/debian-archive-keyring.gpg}" \
        | $sudo tee /etc/apt/sources.list.d/backports.sources >/dev/null
fi
$sudo apt-get update -qq
export DEBIAN_FRONTEND=noninteractive
[ ${#missing[@]} -gt 0 ] && $sudo apt-get install -y -qq "${missing[@]}"
if [ $need_backports = 1 ]; then
    $sudo apt-get install -y -qq -t bookworm-backports mesa-vulkan-drivers libvulkan1
fi

#!/usr/bin/env bash
# Installs the Debian packages hybridvk needs, only those missing. Safe to run repeatedly.
set -euo pipefail
packages=(libvulkan-dev mesa-vulkan-drivers glslang-tools vulkan-validationlayers vulkan-tools
          cmake g++ make clang-format libgl1 libxrender1 python3-venv
          libegl1 libegl-mesa0 libgl1-mesa-dri)  # EGL on llvmpipe: VTK renders offscreen, no display
missing=()
for p in "${packages[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
[ ${#missing[@]} -eq 0 ] && exit 0
echo "installing system packages: ${missing[*]}" >&2
sudo=""
[ "$(id -u)" -eq 0 ] || sudo="sudo"
$sudo apt-get update -qq
DEBIAN_FRONTEND=noninteractive $sudo apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null

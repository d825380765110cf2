#!/usr/bin/env bash
# Unpacks Debian 12's own lavapipe (mesa-vulkan-drivers 22.3.x, from the release suite) into a
# folder, without installing it, and prints the path of an ICD file for it: point VK_DRIVER_FILES
# (or VK_ICD_FILENAMES) there to run hybridvk on the driver users of Debian 12 have unless they
# take the backports one. The tests use it for what only that driver shows (its loop cap, its
# allocation failures) and the driver A/B uses it beside the installed one.
#   scripts/old-lavapipe.sh DIR    (idempotent; exit 1 with one line when the package is not available)
set -euo pipefail
dir=${1:?usage: old-lavapipe.sh DIR}
icd="$dir/lvp_icd.json"
if [ -f "$icd" ]; then echo "$icd"; exit 0; fi
# One unpacking at a time: the test suite's workers may all ask at once.
mkdir -p "$(dirname "$dir")"
exec 9>"$dir.lock"
flock 9
if [ -f "$icd" ]; then echo "$icd"; exit 0; fi
version=$(apt-cache madison mesa-vulkan-drivers 2>/dev/null | awk -F'|' '$2 ~ / 22\.3\./ {gsub(/ /, "", $2); print $2; exit}')
if [ -z "$version" ]; then
  echo "old-lavapipe: no mesa-vulkan-drivers 22.3 in the apt sources" >&2
  exit 1
fi
mkdir -p "$dir"
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
(cd "$tmp" && apt-get download -qq "mesa-vulkan-drivers=$version" >/dev/null 2>&1) || {
  echo "old-lavapipe: apt-get download mesa-vulkan-drivers=$version failed" >&2
  exit 1
}
dpkg -x "$tmp"/mesa-vulkan-drivers_*.deb "$tmp/root"
lib=$(find "$tmp/root" -name libvulkan_lvp.so | head -n 1)
cp "$lib" "$dir/libvulkan_lvp.so"
printf '{"file_format_version": "1.0.0", "ICD": {"library_path": "%s", "api_version": "1.1.230"}}\n' \
  "$(cd "$dir" && pwd)/libvulkan_lvp.so" > "$icd.tmp"
mv "$icd.tmp" "$icd"
echo "$icd"

#!/usr/bin/env bash
# Debian packages that Drake's VTK rendering (the robot's eye cameras) needs on a fresh
# machine. Installs only what is missing; needs root (or sudo) when something is missing.
set -euo pipefail
packages=(libegl1 libgl1 libgl1-mesa-dri libglib2.0-0 libx11-6 libxext6 libxrender1 libxt6 libsm6 libgomp1
          openssl)   # openssl: the test of a TLS Dask scheduler makes its certificate
missing=()
for p in "${packages[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
[ ${#missing[@]} -eq 0 ] && exit 0
if ! command -v apt-get >/dev/null; then
  echo "missing system packages (${missing[*]}) and no apt-get: install them by hand" >&2
  exit 1
fi
sudo=""; [ "$(id -u)" -eq 0 ] || sudo="sudo"
$sudo apt-get update -qq
DEBIAN_FRONTEND=noninteractive $sudo apt-get install -y -qq --no-install-recommends "${missing[@]}"

#!/usr/bin/env bash
# Installs what mvlift's GPU path and tests need on a Debian machine: a Vulkan driver. On a machine
# without a GPU that is Mesa's lavapipe (software Vulkan), from Debian's mesa-vulkan-drivers; fonts
# for the report plots come from fonts-dejavu-core. Safe to run again: it installs only what is
# missing, and does nothing where the packages are already there.
set -euo pipefail

need=()
dpkg -s mesa-vulkan-drivers >/dev/null 2>&1 || need+=(mesa-vulkan-drivers)
dpkg -s fonts-dejavu-core >/dev/null 2>&1 || need+=(fonts-dejavu-core)
if [ ${#need[@]} -gt 0 ]; then
  if [ "$(id -u)" -ne 0 ]; then
    echo "setup: please install ${need[*]} (as root: apt-get install ${need[*]})" >&2
    exit 1
  fi
  echo "setup: installing ${need[*]}"
  apt-get update -q >/dev/null
  DEBIAN_FRONTEND=noninteractive apt-get install -y -q "${need[@]}" >/dev/null
fi
command -v cargo >/dev/null || { echo "setup: cargo not found: install Rust (rustup.rs)" >&2; exit 1; }

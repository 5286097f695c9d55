#!/usr/bin/env bash
# Makes the project's virtual environment VENV (default .venv) and prints its python.
#
# The interpreter is $PYTHON when given (a name on PATH, a path, or a version such as 3.11,
# looked for as below), else the newest supported Python found on the machine (3.13, 3.12,
# then 3.11; each looked for on PATH, then among pyenv's installed versions). Without
# PYTHON an existing VENV of a supported Python is kept; with it, VENV is kept when its
# Python is that version and made anew otherwise. Nothing is installed into the interpreter.
set -euo pipefail
venv="${1:-.venv}"
matrix=(3.13 3.12 3.11)      # newest first: the versions the README reports as measured
supported=("${matrix[@]}")    # the versions find_python looks for

version_of() {   # "3.12" for a working interpreter, nothing otherwise
  "$1" -c 'import sys; print("%d.%d" % sys.version_info[:2])' 2>/dev/null || true
}

find_python() {   # the newest of $supported, on PATH or among pyenv's versions
  local v p
  for v in "${supported[@]}"; do
    for p in "$(command -v "python$v" || true)" \
             $(command -v pyenv >/dev/null && ls -d "$(pyenv root)"/versions/"$v"*/bin/python"$v" 2>/dev/null); do
      [ -n "$p" ] && [ "$(version_of "$p")" = "$v" ] && { echo "$p"; return; }
    done
  done
  echo "no Python ${supported[*]} found: install one or name it with PYTHON=" >&2
  exit 1
}

# Without PYTHON, an existing VENV of a supported Python is kept as it is.
if [ -z "${PYTHON:-}" ] && [ -x "$venv/bin/python" ]; then
  have="$(version_of "$venv/bin/python")"
  if [ -n "$have" ] && [ "$(printf '%s\n' "$have" 3.11 | sort -V | head -1)" = 3.11 ]; then
    echo "$venv/bin/python"; exit 0
  fi
fi
case "${PYTHON:-}" in
  "") python="$(find_python)" ;;
  3.[0-9]*) supported=("$PYTHON"); python="$(find_python)" ;;    # PYTHON=3.11: that version
  *) python="$PYTHON" ;;
esac
want="$(version_of "$python")"
if [ -z "$want" ]; then
  echo "PYTHON=$python does not run" >&2; exit 1
fi
case " ${matrix[*]} " in
  *" $want "*) ;;
  *) [ "$(printf '%s\n' "$want" 3.11 | sort -V | head -1)" = 3.11 ] || {
       echo "Python $want ($python) is older than 3.11, the oldest supported" >&2; exit 1; }
     echo "note: Python $want is newer than the measured matrix (${matrix[*]})" >&2 ;;
esac

if [ -x "$venv/bin/python" ] && [ "$(version_of "$venv/bin/python")" = "$want" ]; then
  echo "$venv/bin/python"; exit 0
fi
rm -rf "$venv"
if ! "$python" -m venv "$venv" >&2; then
  # Debian and Ubuntu ship venv's ensurepip apart, as pythonX.Y-venv.
  if command -v apt-get >/dev/null && [[ "$python" == /usr/bin/* ]]; then
    sudo=""; [ "$(id -u)" -eq 0 ] || sudo="sudo"
    $sudo apt-get update -qq >&2
    DEBIAN_FRONTEND=noninteractive $sudo apt-get install -y -qq "python$want-venv" >&2
    rm -rf "$venv"
    "$python" -m venv "$venv" >&2
  else
    exit 1
  fi
fi
echo "made $venv with Python $want ($python)" >&2
echo "$venv/bin/python"

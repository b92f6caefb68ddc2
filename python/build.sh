#!/usr/bin/env bash
# Builds the lpvmpc wheel with maturin and installs it into a virtual environment.
#
#   python/build.sh             the test environment target/python-venv (created if missing,
#                               with maturin, pytest, numpy and matplotlib from the package
#                               index), the wheel installed into it
#   python/build.sh --wheel     only the wheel, in target/wheels (printed last)
#
# PYTHON (default python3) is the interpreter the environment is made from (CPython >= 3.9).
# Anything missing fails with one line saying what.
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
target="${CARGO_TARGET_DIR:-$root/target}"
case "$target" in /*) ;; *) target="$root/$target" ;; esac
venv="$target/python-venv"
python="${PYTHON:-python3}"
fail() { echo "python/build.sh: $*" >&2; exit 1; }

command -v "$python" >/dev/null 2>&1 || fail "no '$python' found: install CPython >= 3.9 (or set PYTHON=/path/to/python)"
"$python" -c 'import sys; sys.exit(sys.version_info < (3, 9))' ||
  fail "'$python' is $("$python" -c 'import sys; print(sys.version.split()[0])'), the package needs CPython >= 3.9 (set PYTHON=)"
if [ ! -x "$venv/bin/python" ]; then
  if ! "$python" -m venv "$venv" >/dev/null 2>&1; then
    rm -rf "$venv"
    # Debian/Ubuntu ship the venv module separately: install it when we can (as make test does
    # for qemu and the C compiler), else say so.
    if command -v apt-get >/dev/null 2>&1 && [ "$(id -u)" = 0 ]; then
      ver="$("$python" -c 'import sys; print("%d.%d" % sys.version_info[:2])')"
      apt-get install -y -qq "python$ver-venv" >/dev/null 2>&1 || apt-get install -y -qq python3-venv >/dev/null 2>&1 || true
    fi
    "$python" -m venv "$venv" >/dev/null 2>&1 ||
      fail "'$python -m venv' failed: install the venv module (Debian/Ubuntu: apt-get install python3-venv)"
  fi
fi
need=()
for spec in "maturin>=1.5,<2:maturin" "pytest>=7:pytest" "numpy>=1.21:numpy" "matplotlib>=3.5:matplotlib"; do
  "$venv/bin/python" -c "import ${spec##*:}" >/dev/null 2>&1 || need+=("${spec%%:*}")
done
if [ ${#need[@]} -gt 0 ]; then
  "$venv/bin/python" -m pip install --quiet --disable-pip-version-check "${need[@]}" ||
    fail "pip could not install ${need[*]} into $venv (is the package index reachable?)"
fi
mkdir -p "$target/wheels"
rm -f "$target"/wheels/lpvmpc-*.whl
(cd "$root/python" && "$venv/bin/maturin" build --release --quiet -o "$target/wheels" >&2) ||
  fail "maturin build failed (output above)"
wheel="$(ls "$target"/wheels/lpvmpc-*.whl)"
if [ "${1:-}" != "--wheel" ]; then
  "$venv/bin/python" -m pip install --quiet --disable-pip-version-check --force-reinstall --no-deps "$wheel" ||
    fail "pip could not install $wheel into $venv"
fi
echo "$wheel"

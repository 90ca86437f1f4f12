#!/usr/bin/env bash
# Runs a Windows (x86_64-pc-windows-gnu) program under Wine: the cargo runner of the win64 conformance tests,
#
#   CARGO_TARGET_X86_64_PC_WINDOWS_GNU_RUNNER=tests/conformance/wine/run.sh \
#       cargo test --release -p hevsim-conformance --target x86_64-pc-windows-gnu --test arguments
#
# (`cargo xtask test` sets it). The Wine prefix lives in the target directory ($CARGO_TARGET_DIR, else target/),
# as target/wine/prefix, created on first use (`wineboot`, about 5 s, its notes in target/wine/wineboot.log) and
# quiet (WINEDEBUG=-all; no Mono or Gecko installation, no menu entries). The test-only bcryptprimitives.dll
# stand-in (bcryptprimitives.c: Debian's Wine 8 lacks it) is built there with mingw-w64 and found through WINEPATH;
# it is never copied next to an FMU's binaries.
#
# Needs wine64 and gcc-mingw-w64-x86-64 (Debian: apt-get install wine64 gcc-mingw-w64-x86-64).
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
root=$(cd "$here/../../.." && pwd)
target=${CARGO_TARGET_DIR:-$root/target}
wine_dir="$target/wine"
mkdir -p "$wine_dir"
wine=$(command -v wine64 || true)
[ -n "$wine" ] || { [ -x /usr/lib/wine/wine64 ] && wine=/usr/lib/wine/wine64; }
[ -n "$wine" ] || { echo "wine/run.sh: wine64 is not installed (Debian: apt-get install wine64)" >&2; exit 2; }
command -v x86_64-w64-mingw32-gcc >/dev/null || {
    echo "wine/run.sh: x86_64-w64-mingw32-gcc is not installed (Debian: apt-get install gcc-mingw-w64-x86-64)" >&2
    exit 2
}
dll="$wine_dir/stand-in/bcryptprimitives.dll"
if [ ! -f "$dll" ] || [ "$here/bcryptprimitives.c" -nt "$dll" ]; then
    mkdir -p "$wine_dir/stand-in"
    # Built to a temporary name and renamed, so that concurrent runs never load a half-written DLL.
    x86_64-w64-mingw32-gcc -O2 -shared -s -o "$dll.$$" "$here/bcryptprimitives.c" -ladvapi32
    mv -f "$dll.$$" "$dll"
fi
export WINEPREFIX="$wine_dir/prefix"
export WINEDEBUG=-all
export WINEDLLOVERRIDES="mscoree,mshtml=;winemenubuilder.exe=d"
if [ ! -f "$WINEPREFIX/system.reg" ]; then
    # First use: create the prefix now, its notes to a log rather than into the test output.
    "$wine" wineboot.exe --init >"$wine_dir/wineboot.log" 2>&1 || {
        cat "$wine_dir/wineboot.log" >&2
        echo "wine/run.sh: cannot create the Wine prefix $WINEPREFIX" >&2
        exit 2
    }
fi
# Wine maps the Unix root to drive Z:.
export WINEPATH="Z:${wine_dir//\//\\}\\stand-in"
exec "$wine" "$@"

#!/usr/bin/env bash
# The Debian package (packaging/package.cmake), built from this build tree and checked:
#   1. cpack makes facebooth_<version>_<arch>.deb;
#   2. `dpkg-deb -c`: exactly the expected files, with their modes;
#   3. control: name, architecture, dependencies (shlibdeps + the run-time ones),
#      conffiles, and maintainer scripts that parse (sh -n) and do what they must;
#   4. the packaged facebooth, unpacked, finds the packaged model by itself and
#      it is the default (MediaPipe) model;
#   5. the payload guard (check_payload.cmake) refuses an ICT model and a stray file;
#   6. lintian, when installed: no error-level tag.
# Usage: check_deb.sh <build dir> <source dir> <work dir>
set -euo pipefail
build=$(realpath "$1") src=$(realpath "$2") work=$3
rm -rf "$work" && mkdir -p "$work" && work=$(realpath "$work")
fail() { echo "FAIL: $*" >&2; exit 1; }

echo "== 1. cpack"
cpack -G DEB --config "$build/CPackConfig.cmake" -B "$work/out" > "$work/cpack.log" 2>&1 || { cat "$work/cpack.log"; fail "cpack failed"; }
grep "check_payload" "$work/cpack.log" || fail "the payload check did not run"
debs=("$work"/out/facebooth_*.deb)
[ ${#debs[@]} -eq 1 ] && [ -f "${debs[0]}" ] || fail "expected one facebooth_*.deb in $work/out"
deb=${debs[0]}
echo "$(basename "$deb"): $(stat -c %s "$deb") bytes"

echo "== 2. contents"
dpkg-deb -c "$deb" > "$work/contents.txt"
awk '$1 !~ /^d/ {print $1, $6}' "$work/contents.txt" | sort > "$work/files.txt"
cat > "$work/expected.txt" <<'LIST'
-rw-r--r-- ./etc/facebooth/faceboothd.toml
-rw-r--r-- ./usr/lib/systemd/system/faceboothd.service
-rw-r--r-- ./usr/lib/sysusers.d/facebooth.conf
-rw-r--r-- ./usr/lib/udev/rules.d/60-facebooth.rules
-rw-r--r-- ./usr/share/doc/facebooth/changelog.Debian.gz
-rw-r--r-- ./usr/share/doc/facebooth/copyright
-rw-r--r-- ./usr/share/doc/facebooth/daemon.md
-rw-r--r-- ./usr/share/facebooth/default.fbm
-rw-r--r-- ./usr/share/facebooth/face_descriptor.dat
-rw-r--r-- ./usr/share/facebooth/kiosk/index.html
-rwxr-xr-x ./usr/bin/facebooth
-rwxr-xr-x ./usr/bin/faceboothd
LIST
sort -o "$work/expected.txt" "$work/expected.txt"
diff -u "$work/expected.txt" "$work/files.txt" || fail "package contents differ from the list above"
awk '{print $2}' "$work/contents.txt" | grep -qv '^root/root$' && fail "a file not owned by root/root"
echo "$(wc -l < "$work/files.txt") files, as expected"

echo "== 3. control and maintainer scripts"
dpkg-deb -I "$deb" > "$work/info.txt"
field() { dpkg-deb -f "$deb" "$1"; }
[ "$(field Package)" = facebooth ] || fail "Package: $(field Package)"
[ "$(field Architecture)" = "$(dpkg --print-architecture)" ] || fail "Architecture: $(field Architecture)"
deps=$(field Depends)
for d in libdlib-data gstreamer1.0-plugins-good gstreamer1.0-plugins-ugly gstreamer1.0-libav systemd libopencv-core libsystemd0 libcpp-httplib; do
  grep -q "$d" <<<"$deps" || fail "Depends lacks $d: $deps"
done
echo "Depends: $deps"
dpkg-deb -e "$deb" "$work/control"
[ "$(cat "$work/control/conffiles")" = /etc/facebooth/faceboothd.toml ] || fail "conffiles: $(cat "$work/control/conffiles")"
for s in postinst prerm postrm; do
  [ -x "$work/control/$s" ] || fail "$s missing or not executable"
  sh -n "$work/control/$s" || fail "$s does not parse"
done
grep -q 'systemd-sysusers /usr/lib/sysusers.d/facebooth.conf' "$work/control/postinst" || fail "postinst does not create the user"
grep -q 'systemctl daemon-reload' "$work/control/postinst" || fail "postinst does not reload systemd"
grep -q 'udevadm control --reload' "$work/control/postinst" || fail "postinst does not reload udev"
grep -q '/run/systemd/system' "$work/control/postinst" || fail "postinst calls systemctl without systemd running"
grep -q 'systemctl stop faceboothd.service' "$work/control/prerm" || fail "prerm does not stop the service"
grep -q 'daemon-reload' "$work/control/postrm" || fail "postrm does not reload systemd"
dpkg-deb -x "$deb" "$work/root"
echo "conffiles, postinst, prerm, postrm: ok"

echo "== 4. the packaged program and model"
info=$(env -u FACEBOOTH_DATA_DIR "$work/root/usr/bin/facebooth" model info --json)
file=$(sed -n 's/.*"file":"\([^"]*\)".*/\1/p' <<<"$info")
[ "$(readlink -f "$file")" = "$(readlink -f "$work/root/usr/share/facebooth/default.fbm")" ] || fail "facebooth found $file, not the packaged model"
grep -q '"source":"default: MediaPipe' <<<"$info" || fail "the packaged model is not the default one: $info"
"$work/root/usr/bin/faceboothd" --help >/dev/null || fail "faceboothd --help"
file "$work/root/usr/bin/faceboothd" | grep -q 'stripped' && ! file "$work/root/usr/bin/faceboothd" | grep -q 'not stripped' || fail "faceboothd is not stripped"
grep -q 'ExecStart=/usr/bin/faceboothd' "$work/root/usr/lib/systemd/system/faceboothd.service" || fail "unit does not start /usr/bin/faceboothd"
echo "model: $file (default source); binaries run"

echo "== 5. the payload guard"
stage=$work/stage
mkdir -p "$stage"
cp -a "$work/root/." "$stage/"
cmake -DCPACK_TEMPORARY_INSTALL_DIRECTORY="$stage" -P "$src/packaging/check_payload.cmake" >/dev/null || fail "guard refuses the real payload"
printf 'FBMODEL\0xxxxxxxxxxxxxxxxxxxx{"source":"ict:/work/shared/face-data/ict"}' > "$stage/usr/share/facebooth/default.fbm"
if out=$(cmake -DCPACK_TEMPORARY_INSTALL_DIRECTORY="$stage" -P "$src/packaging/check_payload.cmake" 2>&1 | tr -s "\n " "  "; exit "${PIPESTATUS[0]}"); then
  fail "guard let an ICT model through"
fi
grep -q "not built from the default source" <<<"$out" || fail "guard's message: $out"
cp "$work/root/usr/share/facebooth/default.fbm" "$stage/usr/share/facebooth/default.fbm"
touch "$stage/usr/share/facebooth/ict.fbm"
if out=$(cmake -DCPACK_TEMPORARY_INSTALL_DIRECTORY="$stage" -P "$src/packaging/check_payload.cmake" 2>&1 | tr -s "\n " "  "; exit "${PIPESTATUS[0]}"); then
  fail "guard let a stray file through"
fi
grep -q "ict.fbm: not a file the facebooth package may carry" <<<"$out" || fail "guard's message: $out"
echo "guard: refuses an ICT model and a stray file"

echo "== 6. lintian"
if command -v lintian >/dev/null 2>&1; then
  lintian --fail-on error --no-tag-display-limit "$deb" > "$work/lintian.txt" 2>&1 || { cat "$work/lintian.txt"; fail "lintian reports errors"; }
  echo "lintian: no errors ($(grep -c '^W:' "$work/lintian.txt" || true) warnings, in $work/lintian.txt)"
else
  echo "lintian not installed: skipped (apt install lintian)"
fi
echo "ok: $deb"

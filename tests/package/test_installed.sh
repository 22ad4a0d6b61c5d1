#!/usr/bin/env bash
# The Debian package, tested as installed (ctest label `package`, test package.installed):
#   1. builds overstep_<version>_<arch>.deb from the release build tree with cpack (the tree is
#      already built: cpack only installs it into its staging area, strips and archives);
#   2. checks its control data (shlibdeps, conffile, maintainer scripts) and its file list, and
#      runs lintian (no errors allowed);
#   3. unpacks it with dpkg -x into a temporary root and, from /, with the source and build trees
#      hidden behind empty mounts (a private mount namespace, when the machine allows one) and
#      every OVERSTEP_* variable unset, runs the unpacked programs (run_installed.sh): --check-config
#      of the installed configuration, overstepd on it until /readyz is 200 and /metrics counts a
#      walked step, the CLI on the packaged data, and systemd-analyze verify of the installed unit.
# usage: test_installed.sh BUILD_DIR SOURCE_DIR
set -euo pipefail
build=$(realpath "$1")
src=$(realpath "$2")
here=$(dirname "$(realpath "$0")")
work=$(mktemp -d /tmp/overstep-package.XXXXXX)
trap 'rm -rf "$work"' EXIT
t0=$(date +%s)
say() { echo "package test ($(( $(date +%s) - t0 )) s): $*"; }
fail() { echo "package test: FAILED: $*" >&2; exit 1; }

say "cpack (reusing $build)"
rm -f "$build"/package/overstep_*.deb
(cd "$build" && cpack --config CPackConfig.cmake >"$work/cpack.log" 2>&1) || { cat "$work/cpack.log"; fail "cpack"; }
debs=("$build"/package/overstep_*_*.deb)
[ ${#debs[@]} -eq 1 ] && [ -f "${debs[0]}" ] || fail "expected one overstep_<version>_<arch>.deb in $build/package"
deb=${debs[0]}
arch=$(dpkg --print-architecture)
case "$(basename "$deb")" in overstep_*_"$arch".deb) ;; *) fail "file name $(basename "$deb")";; esac
say "built $(basename "$deb") ($(du -h "$deb" | cut -f1))"

# Control data.
dpkg-deb --field "$deb" Depends >"$work/depends"
for d in libc6 libstdc++6 adduser init-system-helpers libyaml-cpp; do
  grep -q "$d" "$work/depends" || fail "Depends lacks $d (dpkg-shlibdeps?): $(cat "$work/depends")"
done
dpkg-deb --ctrl-tarfile "$deb" | tar -t >"$work/control.list"
for f in postinst prerm postrm conffiles md5sums; do grep -qx "./$f" "$work/control.list" || fail "control lacks $f"; done
dpkg-deb --info "$deb" conffiles | grep -qx /etc/overstep/overstepd.yaml || fail "conffile /etc/overstep/overstepd.yaml"
dpkg-deb --info "$deb" postinst | grep -q "deb-systemd-helper" || fail "postinst does not register the unit"

# Files.
dpkg-deb --contents "$deb" | awk '{print $6}' >"$work/files"
for f in ./usr/bin/overstepd ./usr/bin/overstep ./etc/overstep/overstepd.yaml \
         ./lib/systemd/system/overstepd.service \
         ./usr/share/overstep/overstepd.yaml \
         ./usr/share/overstep/robots/lola/robot.yaml ./usr/share/overstep/robots/lola/lola.urdf \
         ./usr/share/overstep/robots/lola/collision.yaml ./usr/share/overstep/robots/lola/walking.yaml \
         ./usr/share/overstep/robots/lola/control.yaml ./usr/share/overstep/robots/planar5/robot.yaml \
         ./usr/share/overstep/scenes/flat_floor.yaml ./usr/share/overstep/scenes/cluttered_course.yaml \
         ./usr/share/overstep/scenarios/minimal.yaml \
         ./usr/share/overstep/recordings/cluttered_course/depth.txt \
         ./usr/share/doc/overstep/README.md ./usr/share/doc/overstep/copyright \
         ./usr/share/doc/overstep/changelog.gz; do
  grep -qx "$f" "$work/files" || fail "the package lacks $f"
done
for f in "$src"/config/scenes/meshes/*; do
  [ -e "$f" ] || continue
  grep -qx "./usr/share/overstep/scenes/meshes/$(basename "$f")" "$work/files" || fail "mesh $(basename "$f")"
done
if grep -v -e '^\./usr/' -e '^\./etc/overstep/' -e '^\./lib/systemd/system/' -e '^\./$' -e '^\./etc/$' \
     -e '^\./lib/$' -e '^\./lib/systemd/$' "$work/files"; then
  fail "files outside /usr, /etc/overstep and /lib/systemd/system (above)"
fi

say "lintian"
lintian --fail-on error --info "$deb" >"$work/lintian.log" 2>&1 || { cat "$work/lintian.log"; fail "lintian reports errors"; }
grep -E '^[EWX]:' "$work/lintian.log" || true

say "dpkg -x"
root="$work/root"
dpkg -x "$deb" "$root"
if links=$(find "$root" -type l); [ -n "$links" ]; then fail "the package holds links: $links"; fi

# Run from /, the trees out of reach, no OVERSTEP_* variable.
hide=("$src")
case "$build/" in "$src"/*) ;; *) hide+=("$build") ;; esac
cp "$here/run_installed.sh" "$work/run_installed.sh"
run=(env -i PATH=/usr/sbin:/usr/bin:/sbin:/bin HOME=/ LANG=C.UTF-8 bash "$work/run_installed.sh" "$root")
cd /
if unshare --mount --propagation private true 2>/dev/null; then
  say "run installed (source and build trees hidden)"
  mounts=""
  for d in "${hide[@]}"; do mounts+="mount -t tmpfs -o size=1m overstep-hidden '$d' && "; done
  unshare --mount --propagation private sh -c "$mounts exec \"\$@\"" sh "${run[@]}"
else
  say "run installed (no mount namespace here: trees not hidden, only unreferenced)"
  "${run[@]}"
fi
say "passed"

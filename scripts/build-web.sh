#!/usr/bin/env bash
# The playground's page web/dist/ without trunk: what `trunk build --release` of web/ makes
# (web/index.html's one directive, `<link data-trunk rel="rust" data-bin="rlsysid-web"
# data-cargo-profile-release="web" data-wasm-opt="0">`, with web/Trunk.toml's defaults and hook),
# from cargo and the wasm-bindgen CLI:
#   cargo build --profile web --target wasm32-unknown-unknown -p rlsysid-web --bin rlsysid-web
#     (by scripts/web-assets.sh, which also copies the bundled episodes and models the page
#     downloads per system into web/dist/assets/)
#   wasm-bindgen --target web --no-typescript --remove-name-section
# (no wasm-opt: binaryen's -Oz takes the module 6 % smaller and its gzip no smaller, in a
# minute more; docs/toolchain.md)
# then web/index.html with the directive replaced by trunk's loader script and trunk's
# preload links (subresource integrity, sha384) at the end of <head>, and the module and
# its glue under content-hashed names (rlsysid-web-<hash>_bg.wasm, rlsysid-web-<hash>.js),
# root-relative: serve web/dist/ at /. The browser test (tests/browser/run.mjs) builds with
# it, so the test command needs no trunk; `cd web && trunk serve` stays the way to open the
# page while editing (trunk: bash scripts/setup.sh tools).
#   bash scripts/build-web.sh
set -euo pipefail
cd "$(dirname "$0")/.."
export PATH="$HOME/.cargo/bin:$PATH"
target=$(realpath -m "${CARGO_TARGET_DIR:-target}")
say() { printf 'build-web: %s\n' "$*"; }

command -v wasm-bindgen >/dev/null || { say "wasm-bindgen is missing: bash scripts/setup.sh wasm" >&2; exit 1; }
want=$(awk '$0 == "name = \"wasm-bindgen\"" { getline; gsub(/version = |"/, ""); print; exit }' Cargo.lock)
if ! wasm-bindgen --version | grep -qF "$want"; then
  say "wasm-bindgen on PATH is $(wasm-bindgen --version), Cargo.lock's wasm-bindgen is $want: bash scripts/setup.sh wasm" >&2
  exit 1
fi

tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
# the same cargo invocation as trunk's (so either reuses the other's build), and the assets
WEB_ASSETS_FIRST="$tmp/first.txt" bash scripts/web-assets.sh "$tmp/assets"
# --remove-name-section: the function names (1.1 MB, 0.3 MB gzip) only name the frames of a
# panic's stack trace; trunk keeps them
wasm-bindgen --target web --no-typescript --remove-name-section --out-dir "$tmp/bindgen" --out-name rlsysid-web \
  "$target/wasm32-unknown-unknown/web/rlsysid-web.wasm"

python3 - web/index.html "$tmp/bindgen" "$tmp/dist" "$tmp/first.txt" <<'PY'
import base64, hashlib, os, re, shutil, sys

index, bindgen, dist, first = sys.argv[1:]
html = open(index, encoding="utf-8").read()
directives = re.findall(r"<[^>]*\bdata-trunk\b[^>]*>", html)
link = r'<link data-trunk rel="rust" data-bin="rlsysid-web" data-cargo-profile-release="web" data-wasm-opt="0" />'
if directives != [link]:
    sys.exit(
        "build-web: web/index.html's trunk directives are not the one this script reproduces\n"
        f"  expected: {link}\n  found:    {directives}\n"
        "  build with trunk (cd web && trunk build --release) or teach scripts/build-web.sh the new directive"
    )

os.makedirs(dist)
shutil.copytree(os.path.join(os.path.dirname(bindgen), "assets"), os.path.join(dist, "assets"))
wasm_src = os.path.join(bindgen, "rlsysid-web_bg.wasm")
js_src = os.path.join(bindgen, "rlsysid-web.js")
digest = hashlib.sha256(open(wasm_src, "rb").read()).hexdigest()[:16]
name = f"rlsysid-web-{digest}"
wasm, js = f"{name}_bg.wasm", f"{name}.js"
shutil.copyfile(wasm_src, os.path.join(dist, wasm))
shutil.copyfile(js_src, os.path.join(dist, js))

def sri(path):
    return "sha384-" + base64.b64encode(hashlib.sha384(open(path, "rb").read()).digest()).decode()

# trunk's preloads: the glue (and any wasm-bindgen snippets) as module preloads, the module
preload = [f'<link rel="modulepreload" href="/{js}" crossorigin="anonymous" integrity="{sri(os.path.join(dist, js))}">']
snippets = os.path.join(bindgen, "snippets")
if os.path.isdir(snippets):
    shutil.copytree(snippets, os.path.join(dist, "snippets"))
    for top, _, files in sorted(os.walk(os.path.join(dist, "snippets"))):
        for f in sorted(files):
            p = os.path.join(top, f)
            href = "/" + os.path.relpath(p, dist).replace(os.sep, "/")
            preload.append(f'<link rel="modulepreload" href="{href}" crossorigin="anonymous" integrity="{sri(p)}">')
preload.append(
    f'<link rel="preload" href="/{wasm}" crossorigin="anonymous" integrity="{sri(os.path.join(dist, wasm))}" as="fetch" type="application/wasm">'
)
# the files of the system the page opens on, which the app fetches from assets/ once it
# runs: preloaded, they download beside the module instead of after it (the same mode and
# credentials as the app's fetch, so the browser hands it the preloaded response)
for name in open(first, encoding="utf-8").read().split():
    preload.append(f'<link rel="preload" href="/assets/{name}" crossorigin="anonymous" as="fetch">')
# trunk's default loader (wasm-bindgen ≥ 0.2.93: init takes an object; the bindings on window)
script = f"""
<script type="module">
import init, * as bindings from '/{js}';
const wasm = await init({{ module_or_path: '/{wasm}' }});


window.wasmBindings = bindings;


dispatchEvent(new CustomEvent("TrunkApplicationStarted", {{detail: {{wasm}}}}));

</script>"""
html = html.replace(link, script, 1)
if html.count("</head>") != 1:
    sys.exit("build-web: web/index.html needs exactly one </head>")
html = html.replace("</head>", "".join(preload) + "</head>", 1)
open(os.path.join(dist, "index.html"), "w", encoding="utf-8").write(html)
print(f"build-web: web/dist/: index.html, {js}, {wasm} ({os.path.getsize(os.path.join(dist, wasm)) / 1e6:.1f} MB)")
PY
# replace web/dist only once the page is complete (the old one goes with $tmp)
if [ -d web/dist ]; then mv web/dist "$tmp/old"; fi
mv "$tmp/dist" web/dist

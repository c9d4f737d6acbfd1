#!/usr/bin/env python3
"""Check the built book in headless Chromium, offline, with the standard library only.

Usage::

    python tools/check_site.py _build/html [--screenshots DIR] [--chromium PATH]

Two passes:

1. **Links** (no browser): every ``.html`` file under the site is parsed with
   :mod:`html.parser`; every relative ``href``/``src`` must name an existing file,
   and every ``#fragment`` an ``id`` (or ``name``) in the page it points to.
2. **Browser**: each page is opened from ``file://`` in Debian's ``chromium``,
   driven through the DevTools protocol over ``--remote-debugging-pipe``
   (NUL-delimited JSON on file descriptors 3 and 4, so no WebSocket client is
   needed). A page fails if it does not fire its load event, throws an uncaught
   JavaScript exception, logs a console error, fails to load a local resource,
   or has an ``<img>`` that is not complete with ``naturalWidth > 0``. Requests
   to other hosts are counted as failures too: the book must work offline.

A page holding the front explorer (:mod:`fosp_utils.explorer`) must also load
BokehJS from the page or the site, render its plots on canvases of non-zero
size, draw a design's response when the (real, DevTools-dispatched) mouse
hovers it, select it and draw its response when clicked, and hide a front when its chi check
box is cleared. At least one page must hold the explorer (``--no-explorer``
lifts this).

Screenshots of the landing page (and of every page whose path matches
``--shoot``, by default the chapter with the paper's Fig. 5) are saved as PNG.

Exit status 0 when every check passes, 1 otherwise; one line per problem.
"""

from __future__ import annotations

import argparse
import base64
import fcntl
import json
import os
import select
import shutil
import subprocess
import sys
import tempfile
import time
from html.parser import HTMLParser
from pathlib import Path
from urllib.parse import unquote, urldefrag, urlsplit

CHROMIUM_FLAGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--no-first-run",
    "--no-default-browser-check",
    "--hide-scrollbars",
    "--window-size=1280,900",
    "--allow-file-access-from-files",
]

# Images must have rendered; lazy images are switched to eager and awaited first.
IMAGES_JS = r"""
(async () => {
  const imgs = Array.from(document.images);
  for (const im of imgs) { if (im.loading === "lazy") im.loading = "eager"; }
  await Promise.all(imgs.map(im => im.complete ? null : new Promise(res => {
    im.addEventListener("load", res); im.addEventListener("error", res);
    setTimeout(res, 10000);
  })));
  return JSON.stringify({
    title: document.title,
    n: imgs.length,
    bad: imgs.filter(im => !(im.complete && im.naturalWidth > 0))
             .map(im => im.getAttribute("src")),
    mathjax: (typeof MathJax !== "undefined" && MathJax.startup)
             ? await MathJax.startup.promise.then(() => "ok", e => "error: " + e) : "absent",
    mjx_errors: document.querySelectorAll("mjx-merror, .MathJax_Error").length,
  });
})()
"""

# The front explorer (an element of class "fosp-explorer", see fosp_utils.explorer):
# BokehJS must come from the page itself, the plots must render, and a real mouse
# hover and click on a design must change the response drawn. EXPLORER_SETUP
# waits for the canvases, then picks two designs far from any other one (so the
# pointer hits one glyph only) and returns their viewport coordinates.
EXPLORER_SETUP_JS = r"""
(async () => {
  const out = {present: document.querySelectorAll(".fosp-explorer").length > 0};
  if (!out.present) return JSON.stringify(out);
  const canvases = () => {
    const found = [];
    const walk = root => root.querySelectorAll("*").forEach(el => {
      if (el.tagName === "CANVAS") found.push(el);
      if (el.shadowRoot) walk(el.shadowRoot);
    });
    walk(document);
    return found.filter(c => c.width > 0 && c.height > 0);
  };
  const ready = () => typeof Bokeh !== "undefined" && Bokeh.documents.length > 0
    && canvases().length > 0;
  const deadline = Date.now() + 15000;
  while (!ready() && Date.now() < deadline) await new Promise(r => setTimeout(r, 100));
  out.bokeh = typeof Bokeh !== "undefined";
  // where BokehJS came from: a <script src> naming it, or the page's own inline bundle
  out.bokeh_scripts = Array.from(document.scripts)
    .filter(s => s.src ? /bokeh/i.test(s.src) : s.text.length > 100000 && s.text.includes("Bokeh"))
    .map(s => s.src || "inline");
  out.canvases = canvases().map(c => [c.width, c.height]);
  if (!ready()) return JSON.stringify(out);
  const doc = Bokeh.documents[0];
  const plot = doc.get_model_by_name("fosp-fronts-plot");
  const pv = Bokeh.index.find_one(plot);
  const fronts = plot.renderers.filter(r => (r.data_source.name || "").startsWith("fosp-front-"));
  out.fronts = fronts.length;
  pv.el.scrollIntoView({block: "center"});
  await new Promise(r => requestAnimationFrame(() => requestAnimationFrame(r)));
  const box = pv.canvas_view.el.getBoundingClientRect();
  const pts = [];
  fronts.forEach((r, f) => r.data_source.data.itae.forEach((x, i) => pts.push({
    f, i, name: r.data_source.name,
    x: box.left + pv.frame.x_scale.compute(x),
    y: box.top + pv.frame.y_scale.compute(r.data_source.data.energy[i])})));
  for (const p of pts) {
    p.gap = Math.min(...pts.filter(q => q !== p).map(q => Math.hypot(q.x - p.x, q.y - p.y)));
  }
  const inside = p => p.x > box.left + pv.frame.bbox.x0 + 4 && p.x < box.left + pv.frame.bbox.x1 - 4
    && p.y > box.top + pv.frame.bbox.y0 + 4 && p.y < box.top + pv.frame.bbox.y1 - 4;
  out.targets = pts.filter(inside).sort((a, b) => b.gap - a.gap).slice(0, 2);
  return JSON.stringify(out);
})()
"""

# What the response plots show now, and what the design `name`/`i` would show.
EXPLORER_STATE_JS = r"""
((name, i) => {
  const doc = Bokeh.documents[0];
  const resp = doc.get_model_by_name("fosp-response");
  const src = doc.get_model_by_name(name);
  const sum = a => Array.from(a).reduce((s, v) => s + v, 0);
  return JSON.stringify({
    shown: [resp.data.t.length, sum(resp.data.y), sum(resp.data.u)],
    design: [src.data.t[i].length, sum(src.data.y[i]), sum(src.data.u[i])],
    selected: Array.from(src.selected.indices),
  });
})
"""

# Untick the first chi with a click on its check box: its front must disappear,
# the others stay; a second click brings it back. (CustomJS runs asynchronously.)
EXPLORER_BOXES_JS = r"""
(async () => {
  const doc = Bokeh.documents[0];
  const plot = doc.get_model_by_name("fosp-fronts-plot");
  const fronts = plot.renderers.filter(r => (r.data_source.name || "").startsWith("fosp-front-"));
  const boxes = Bokeh.index.find_one(doc.get_model_by_name("fosp-chi-boxes"));
  const inputs = Array.from((boxes.shadow_el || boxes.el).querySelectorAll("input[type=checkbox]"));
  const pause = () => new Promise(r => setTimeout(r, 300));
  if (!inputs.length) return JSON.stringify({inputs: 0});
  inputs[0].click();
  await pause();
  const hidden = fronts.map(r => !r.visible);
  inputs[0].click();
  await pause();
  return JSON.stringify({inputs: inputs.length, hidden, restored: fronts.every(r => r.visible)});
})()
"""


# --------------------------------------------------------------------------
# pass 1: links
# --------------------------------------------------------------------------


class _PageParser(HTMLParser):
    def __init__(self) -> None:
        super().__init__(convert_charrefs=True)
        self.ids: set[str] = set()
        self.refs: list[tuple[str, str]] = []   # (attribute, value)
        self.refresh: str | None = None

    def handle_starttag(self, tag, attrs):
        a = dict(attrs)
        for key in ("id", "name") if tag in ("a", "span", "div", "section") else ("id",):
            if a.get(key):
                self.ids.add(a[key])
        if tag in ("a", "link", "area") and a.get("href") is not None:
            if not (tag == "link" and a.get("rel") in ("preconnect", "dns-prefetch")):
                self.refs.append(("href", a["href"]))
        if tag in ("img", "script", "iframe", "source") and a.get("src"):
            self.refs.append(("src", a["src"]))
        if tag == "meta" and (a.get("http-equiv") or "").lower() == "refresh":
            content = a.get("content") or ""
            if "url=" in content.lower():
                self.refresh = content[content.lower().index("url=") + 4:].strip()
                self.refs.append(("refresh", self.refresh))


def _parse(path: Path) -> _PageParser:
    parser = _PageParser()
    parser.feed(path.read_text(encoding="utf-8", errors="replace"))
    return parser


def check_links(site: Path) -> tuple[list[str], list[Path]]:
    """Return (problems, html pages) for the site rooted at ``site``."""
    # _static/ and _sources/ hold theme templates and copies of sources, not pages
    pages = sorted(p for p in site.rglob("*.html")
                   if not p.relative_to(site).parts[0].startswith("_"))
    parsed = {p.resolve(): _parse(p) for p in pages}
    problems = []
    for page, parser in parsed.items():
        for attr, value in parser.refs:
            value = value.strip()
            parts = urlsplit(value)
            if parts.scheme in ("http", "https", "mailto", "data", "javascript", "tel") \
                    or value.startswith("//"):
                continue
            if parts.scheme and parts.scheme != "file":
                problems.append(f"{page.relative_to(site.resolve())}: odd URL {value!r}")
                continue
            target_part, fragment = urldefrag(value)
            target_path = unquote(urlsplit(target_part).path)
            target = page if not target_path else (page.parent / target_path).resolve()
            if target.is_dir():
                target = target / "index.html"
            rel = page.relative_to(site.resolve())
            if not target.exists():
                problems.append(f"{rel}: broken {attr} {value!r}")
                continue
            if site.resolve() not in target.parents and target != site.resolve():
                problems.append(f"{rel}: {attr} {value!r} leaves the site")
                continue
            if fragment and target.suffix == ".html":
                ids = parsed[target].ids if target in parsed else _parse(target).ids
                if unquote(fragment) not in ids:
                    problems.append(f"{rel}: {attr} {value!r}: no id {fragment!r} in target")
    return problems, pages


# --------------------------------------------------------------------------
# pass 2: the browser
# --------------------------------------------------------------------------


class DevToolsPipe:
    """Chromium driven over --remote-debugging-pipe (fd 3: commands in, fd 4: out)."""

    def __init__(self, chromium: str, profile: str, log) -> None:
        to_child_r, self._to_child = os.pipe()
        self._from_child, from_child_w = os.pipe()

        def wire_fds():  # runs in the child: put the pipe ends on fds 3 and 4
            a = fcntl.fcntl(to_child_r, fcntl.F_DUPFD, 10)
            b = fcntl.fcntl(from_child_w, fcntl.F_DUPFD, 10)
            os.dup2(a, 3)
            os.dup2(b, 4)
            os.set_inheritable(3, True)
            os.set_inheritable(4, True)

        self.proc = subprocess.Popen(
            [chromium, *CHROMIUM_FLAGS, f"--user-data-dir={profile}",
             "--remote-debugging-pipe", "about:blank"],
            stdin=subprocess.DEVNULL, stdout=log, stderr=log,
            pass_fds=(3, 4), preexec_fn=wire_fds,
        )
        os.close(to_child_r)
        os.close(from_child_w)
        self._buffer = b""
        self._next_id = 0
        self.events: list[dict] = []

    def _read_message(self, timeout: float) -> dict | None:
        deadline = time.monotonic() + timeout
        while b"\0" not in self._buffer:
            left = deadline - time.monotonic()
            if left <= 0:
                return None
            ready, _, _ = select.select([self._from_child], [], [], left)
            if not ready:
                return None
            chunk = os.read(self._from_child, 1 << 20)
            if not chunk:
                raise RuntimeError("chromium closed the DevTools pipe")
            self._buffer += chunk
        raw, self._buffer = self._buffer.split(b"\0", 1)
        return json.loads(raw)

    def send(self, method: str, params: dict | None = None, session: str | None = None,
             timeout: float = 30.0) -> dict:
        self._next_id += 1
        msg = {"id": self._next_id, "method": method, "params": params or {}}
        if session:
            msg["sessionId"] = session
        os.write(self._to_child, json.dumps(msg).encode() + b"\0")
        deadline = time.monotonic() + timeout
        while True:
            reply = self._read_message(deadline - time.monotonic())
            if reply is None:
                raise TimeoutError(f"no reply to {method} within {timeout} s")
            if reply.get("id") == self._next_id:
                if "error" in reply:
                    raise RuntimeError(f"{method}: {reply['error']}")
                return reply.get("result", {})
            self.events.append(reply)

    def wait_for(self, method: str, session: str, timeout: float) -> bool:
        deadline = time.monotonic() + timeout
        while True:
            for i, ev in enumerate(self.events):
                if ev.get("method") == method and ev.get("sessionId") == session:
                    del self.events[i]
                    return True
            msg = self._read_message(deadline - time.monotonic())
            if msg is None:
                return False
            self.events.append(msg)

    def drain(self, seconds: float) -> None:
        deadline = time.monotonic() + seconds
        while (msg := self._read_message(max(0.0, deadline - time.monotonic()))) is not None:
            self.events.append(msg)

    def close(self) -> None:
        try:
            self.send("Browser.close", timeout=5.0)
        except Exception:  # noqa: BLE001 - closing anyway
            pass
        try:
            self.proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait()
        os.close(self._to_child)
        os.close(self._from_child)


def _problems_from_events(events: list[dict], session: str) -> list[str]:
    out = []
    for ev in events:
        if ev.get("sessionId") != session:
            continue
        method, p = ev.get("method"), ev.get("params", {})
        if method == "Runtime.exceptionThrown":
            d = p.get("exceptionDetails", {})
            text = d.get("exception", {}).get("description") or d.get("text")
            out.append(f"JavaScript exception: {text} ({d.get('url', '')}:{d.get('lineNumber')})")
        elif method == "Runtime.consoleAPICalled" and p.get("type") in ("error", "assert"):
            args = " ".join(str(a.get("value", a.get("description", "")))
                            for a in p.get("args", []))
            out.append(f"console.{p['type']}: {args}")
        elif method == "Log.entryAdded" and p.get("entry", {}).get("level") == "error":
            e = p["entry"]
            out.append(f"log error ({e.get('source')}): {e.get('text')} {e.get('url', '')}")
        elif method == "Network.loadingFailed" and not p.get("canceled"):
            out.append(f"failed to load: {p.get('errorText')} (request {p.get('requestId')})")
        elif method == "Network.requestWillBeSent":
            url = p.get("request", {}).get("url", "")
            if not url.startswith(("file:", "data:", "about:", "blob:")):
                out.append(f"request leaves the site (the book must work offline): {url}")
    return out


def _evaluate(browser: DevToolsPipe, session: str, expression: str) -> dict:
    result = browser.send("Runtime.evaluate", {"expression": expression, "awaitPromise": True,
                                               "returnByValue": True}, session=session, timeout=60)
    if "exceptionDetails" in result:
        raise RuntimeError(result["exceptionDetails"].get("exception", {}).get("description")
                           or result["exceptionDetails"].get("text"))
    return json.loads(result.get("result", {}).get("value") or "{}")


def check_explorer(browser: DevToolsPipe, session: str) -> tuple[bool, list[str]]:
    """(page holds the explorer, problems) for the page open in ``session``."""
    try:
        setup = _evaluate(browser, session, EXPLORER_SETUP_JS)
    except RuntimeError as e:
        return True, [f"explorer: setup failed: {e}"]
    if not setup.get("present"):
        return False, []
    problems = []
    if not setup.get("bokeh"):
        return True, ["explorer: BokehJS did not load"]
    scripts = setup.get("bokeh_scripts", [])
    if not scripts or any(not (s == "inline" or s.startswith("file:")) for s in scripts):
        problems.append(f"explorer: BokehJS not served by the site itself: {scripts}")
    if not setup.get("canvases"):
        return True, problems + ["explorer: no canvas of non-zero size (plot did not render)"]
    targets = setup.get("targets", [])
    if setup.get("fronts", 0) < 2 or len(targets) < 2:
        return True, problems + [f"explorer: {setup.get('fronts', 0)} fronts, "
                                 f"{len(targets)} designs to point at"]

    def state(t):
        return _evaluate(browser, session,
                         f"{EXPLORER_STATE_JS}({json.dumps(t['name'])}, {int(t['i'])})")

    def mouse(kind, t, **extra):
        browser.send("Input.dispatchMouseEvent", {"type": kind, "x": t["x"], "y": t["y"],
                                                  **extra}, session=session)

    hover, tap = targets
    before = state(hover)["shown"]
    mouse("mouseMoved", hover)
    browser.drain(0.5)
    after = state(hover)
    if after["shown"] == before or after["shown"] != after["design"]:
        problems.append(f"explorer: hovering {hover['name']} #{hover['i']} did not draw its "
                        f"response (shown {after['shown']}, design {after['design']})")
    mouse("mouseMoved", tap)
    for kind in ("mousePressed", "mouseReleased"):
        mouse(kind, tap, button="left", buttons=1 if kind == "mousePressed" else 0,
              clickCount=1)
    browser.drain(0.5)
    clicked = state(tap)
    if clicked["selected"] != [tap["i"]] or clicked["shown"] != clicked["design"]:
        problems.append(f"explorer: clicking {tap['name']} #{tap['i']} did not select it and "
                        f"draw its response ({clicked})")
    boxes = _evaluate(browser, session, EXPLORER_BOXES_JS)
    if boxes.get("hidden", [])[:1] != [True] or any(boxes.get("hidden", [])[1:]) \
            or not boxes.get("restored"):
        problems.append(f"explorer: the chi check boxes do not hide and show the fronts ({boxes})")
    return True, problems


def check_pages(site: Path, pages: list[Path], chromium: str, shots: Path | None,
                shoot: list[str], timeout: float, require_explorer: bool = True) -> list[str]:
    problems = []
    profile = tempfile.mkdtemp(prefix="check-site-chromium-")
    log_path = Path(profile) / "chromium.log"
    with log_path.open("wb") as log:
        browser = DevToolsPipe(chromium, profile, log)
        try:
            landing = (site / "index.html").resolve()
            explorers = 0
            for page in pages:
                rel = page.relative_to(site)
                target = browser.send("Target.createTarget", {"url": "about:blank"})["targetId"]
                session = browser.send("Target.attachToTarget",
                                       {"targetId": target, "flatten": True})["sessionId"]
                for domain in ("Page", "Runtime", "Log", "Network"):
                    browser.send(f"{domain}.enable", session=session)
                nav = browser.send("Page.navigate", {"url": page.resolve().as_uri()},
                                   session=session)
                if nav.get("errorText"):
                    problems.append(f"{rel}: navigation failed: {nav['errorText']}")
                if not browser.wait_for("Page.loadEventFired", session, timeout):
                    problems.append(f"{rel}: no load event within {timeout} s")
                browser.drain(0.3)
                result = browser.send("Runtime.evaluate",
                                      {"expression": IMAGES_JS, "awaitPromise": True,
                                       "returnByValue": True}, session=session, timeout=60)
                info = json.loads(result.get("result", {}).get("value") or "{}")
                if "exceptionDetails" in result:
                    problems.append(f"{rel}: image check failed: {result['exceptionDetails']}")
                for src in info.get("bad", []):
                    problems.append(f"{rel}: image did not render: {src}")
                if info.get("mathjax", "absent").startswith("error"):
                    problems.append(f"{rel}: MathJax {info['mathjax']}")
                if info.get("mjx_errors"):
                    problems.append(f"{rel}: {info['mjx_errors']} MathJax formula errors")
                has_explorer, found = check_explorer(browser, session)
                explorers += has_explorer
                problems += [f"{rel}: {p}" for p in found]
                browser.drain(0.2)
                problems += [f"{rel}: {p}" for p in _problems_from_events(browser.events, session)]
                browser.events = [e for e in browser.events if e.get("sessionId") != session]
                wanted = page.resolve() == landing or any(s in str(rel) for s in shoot)
                if shots is not None and wanted:
                    shots.mkdir(parents=True, exist_ok=True)
                    png = browser.send("Page.captureScreenshot", {"format": "png"},
                                       session=session)["data"]
                    name = "landing.png" if page.resolve() == landing else \
                        str(rel.with_suffix("")).replace(os.sep, "__") + ".png"
                    (shots / name).write_bytes(base64.b64decode(png))
                    print(f"screenshot: {shots / name}")
                print(f"ok   {rel}  ({info.get('n', 0)} images)" if not any(
                    p.startswith(f"{rel}:") for p in problems) else f"FAIL {rel}")
                browser.send("Target.closeTarget", {"targetId": target})
        finally:
            browser.close()
    shutil.rmtree(profile, ignore_errors=True)
    if require_explorer and not explorers:
        problems.append("no page holds the front explorer (an element of class fosp-explorer)")
    return problems


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("site", type=Path, help="the built site, e.g. _build/html")
    ap.add_argument("--screenshots", type=Path, default=None, help="folder for PNG screenshots")
    ap.add_argument("--shoot", action="append", default=None,
                    help="also screenshot pages whose path contains this (repeatable); "
                         "default: the Fig. 5 chapter ('04-') and the front explorer ('A3-')")
    ap.add_argument("--no-explorer", action="store_true",
                    help="do not require a page with the front explorer")
    ap.add_argument("--chromium", default=shutil.which("chromium") or "chromium")
    ap.add_argument("--timeout", type=float, default=30.0, help="seconds per page load")
    args = ap.parse_args(argv)

    site = args.site.resolve()
    if not (site / "index.html").is_file():
        print(f"no index.html in {site}; build the book first (make book)", file=sys.stderr)
        return 1
    if shutil.which(args.chromium) is None:
        print(f"{args.chromium} not found; install it with: "
              "apt-get update && apt-get install -y --no-install-recommends chromium",
              file=sys.stderr)
        return 1
    problems, pages = check_links(site)
    # Search and index pages carry no content of ours but are checked for links above.
    problems += check_pages(site, pages, args.chromium, args.screenshots,
                            args.shoot if args.shoot is not None else ["04-", "A3-"],
                            args.timeout, require_explorer=not args.no_explorer)
    for p in problems:
        print(f"problem: {p}")
    print(f"{len(pages)} pages checked, {len(problems)} problems")
    return 1 if problems else 0


if __name__ == "__main__":
    sys.exit(main())

#!/usr/bin/env python3
"""Times a `mvlift view` page in headless Chromium, in real time (a tiny DevTools-protocol client
over --remote-debugging-pipe, standard library only): how long the page takes from navigation to
drawing its first frame, how long drawing one frame takes (a frame's skeletons updated and
rendered, as playback does, over the first 300 frames), and in 5 seconds of playback the capture frames advanced per second
(the capture's rate, whatever the drawing costs: a slow machine skips frames) and the frames
drawn per second. The numbers are in BENCHMARKS.md.

    python3 scripts/bench-view.py VIEW.html [--chromium /usr/bin/chromium] [--size 1000x700]

The 3D is drawn by Chromium's software WebGL (--disable-gpu: SwiftShader), slower than any GPU."""
import argparse, json, os, shutil, subprocess, sys, tempfile, time

FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--enable-unsafe-swiftshader", "--disable-quic",
         "--no-first-run", "--disable-background-networking", "--disable-component-update", "--disable-sync"]


class Cdp:
    """DevTools protocol over the pipe: Chromium reads commands from its fd 3, answers on fd 4."""

    def __init__(self, chromium, profile):
        to_child_r, self.to_child = os.pipe()
        self.from_child, from_child_w = os.pipe()

        def fds():
            # the pipe's ends onto 3 and 4 (inheritable); every other pipe fd closes on exec
            a, b = os.dup(to_child_r), os.dup(from_child_w)
            os.dup2(a, 3)
            os.dup2(b, 4)

        self.proc = subprocess.Popen([chromium, *FLAGS, f"--user-data-dir={profile}", "--remote-debugging-pipe", "about:blank"],
                                     preexec_fn=fds, close_fds=False,
                                     stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        os.close(to_child_r)
        os.close(from_child_w)
        self.next_id, self.buf, self.session = 0, b"", None

    def call(self, method, params=None, session=True):
        self.next_id += 1
        msg = {"id": self.next_id, "method": method, "params": params or {}}
        if session and self.session:
            msg["sessionId"] = self.session
        os.write(self.to_child, json.dumps(msg).encode() + b"\0")
        while True:
            while b"\0" not in self.buf:
                chunk = os.read(self.from_child, 1 << 20)
                if not chunk:
                    raise RuntimeError("chromium closed the pipe")
                self.buf += chunk
            raw, self.buf = self.buf.split(b"\0", 1)
            reply = json.loads(raw)
            if reply.get("id") == self.next_id:
                if "error" in reply:
                    raise RuntimeError(f"{method}: {reply['error']}")
                return reply["result"]

    def js(self, expr):
        r = self.call("Runtime.evaluate", {"expression": expr, "awaitPromise": True, "returnByValue": True})
        if "exceptionDetails" in r:
            raise RuntimeError(r["exceptionDetails"])
        return r["result"].get("value")


def cpu_seconds(root):
    """User + system CPU time of `root` and every process below it (Chromium's renderer, GPU
    and utility processes): a measure of the work that the machine's load does not change."""
    parent, times = {}, {}
    for pid in filter(str.isdigit, os.listdir("/proc")):
        try:
            fields = open(f"/proc/{pid}/stat").read().rsplit(")", 1)[1].split()
        except OSError:
            continue
        parent[int(pid)] = int(fields[1])
        times[int(pid)] = (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")
    def under(p):
        while p > 1:
            if p == root:
                return True
            p = parent.get(p, 0)
        return False
    return sum(t for p, t in times.items() if under(p))


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("page")
    ap.add_argument("--chromium", default=shutil.which("chromium") or "chromium")
    ap.add_argument("--size", default="1000x700")
    a = ap.parse_args()
    w, h = a.size.split("x")
    profile = tempfile.mkdtemp(prefix="mvlift-bench-view-")
    cdp = Cdp(a.chromium, profile)
    try:
        target = cdp.call("Target.createTarget", {"url": "about:blank"})["targetId"]
        cdp.session = cdp.call("Target.attachToTarget", {"targetId": target, "flatten": True})["sessionId"]
        # a tab in front: a background one gets its animation frames throttled
        cdp.call("Page.bringToFront")
        cdp.call("Emulation.setFocusEmulationEnabled", {"enabled": True})
        cdp.call("Emulation.setDeviceMetricsOverride", {"width": int(w), "height": int(h), "deviceScaleFactor": 1, "mobile": False})
        url = "file://" + os.path.abspath(a.page)
        t0, c0 = time.time(), cpu_seconds(cdp.proc.pid)
        cdp.call("Page.navigate", {"url": url})
        while True:
            status = cdp.js("document.body ? document.body.dataset.status : 'loading'")
            if status != "loading":
                break
            if time.time() - t0 > 120:
                sys.exit("not ready after 120 s")
            time.sleep(0.02)
        ready, cpu = time.time() - t0, cpu_seconds(cdp.proc.pid) - c0
        if status != "ready":
            errors = cdp.js("document.getElementById('errors').textContent")
            sys.exit(f"status {status}: {errors}")
        info = cdp.js("({frames: mvliftApp.seq.frames, fps: mvliftApp.seq.head.fps, entries: mvliftApp.scene.entries, decode: Number(document.body.dataset.loadMs)})")
        per_frame = cdp.js("""(() => { const app = mvliftApp, n = Math.min(300, app.seq.frames);
            app.playing = true; const t = performance.now();
            for (let i = 0; i < n; i++) { app.showFrame(i); app.world.render(); }
            app.world.renderer.getContext().finish(); app.playing = false; return (performance.now() - t) / n; })()""")
        cdp.js("mvliftApp.showFrame(0); mvliftApp.play(); 0")
        (start, r1), t1 = cdp.js("[mvliftApp.played, mvliftApp.renders]"), time.time()
        time.sleep(5)
        (end, r2), t2 = cdp.js("[mvliftApp.played, mvliftApp.renders]"), time.time()
        cdp.js("mvliftApp.pause(); 0")
        played, drawn = (end - start) / (t2 - t1), (r2 - r1) / (t2 - t1)
        size = os.path.getsize(a.page)
        print(f"{a.page}: {size / 1e6:.1f} MB, {info['entries']} person-frames ({size / max(1, info['entries']):.0f} bytes each), {info['frames']} frames at {info['fps']} fps")
        print(f"  ready (first frame drawn) {ready:.2f} s after navigation ({cpu:.2f} CPU seconds over Chromium's processes; load average {os.getloadavg()[0]:.1f}), of which {info['decode'] / 1000:.2f} s reading the scene")
        print(f"  one frame updated and drawn: {per_frame:.1f} ms (software WebGL, {a.size})")
        print(f"  playback: {played:.1f} capture frames/s advanced (the capture's rate: {info['fps']}), {drawn:.1f} frames/s drawn")
    finally:
        cdp.proc.kill()
        shutil.rmtree(profile, ignore_errors=True)


if __name__ == "__main__":
    main()

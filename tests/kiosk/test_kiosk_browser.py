#!/usr/bin/python3
"""The kiosk page in a real browser (Debian's chromium, headless, through
chromedriver and python3-selenium) against faceboothd on the fake camera.

Steps, each with a screenshot in --out (01-loaded.png ... 06-camera-error.png, and
02b-composite.png):
  1. the page loads: title, the record button, the target's thumbnail decoded;
  2. the preview shows frames: the <img> stream decodes, two canvas copies of
     it 0.6 s apart differ, the daemon's preview frame count grows, and the
     fixture's face is found ("Ready!");
  2b. the view toggle shows the live composite (/kiosk/composite.mjpg): the
     <img> decodes at the target's size, two canvas copies 1 s apart differ,
     the daemon's composited count grows (a face put in, not the target
     passed through), the camera stream is closed; the composite stays on
     through the take and keeps composing while it records;
  3. clicking Record starts a take: the page's state becomes "recording" and,
     once frames arrive, the countdown shows 1..3 (a 3 s take);
  4. the progress bar advances while processing (two rising values > 0);
  5. the result video plays: currentTime grows by >= 0.5 s in 1.5 s, and the
     take's report is shown;
  5b. take it home: the QR code on the result screen, read back from a
     screenshot of it by zbarimg (zbar-tools), is a link on the share
     listener (127.0.0.1 here, the booth's LAN address on a booth) whose
     bytes are the result's; nothing else is reachable on that listener;
  5c. the link expires (expires_min = 0.25: 404 within a second of its end),
     and the page then shows a new QR code with a new link that works;
  5d. "Delete my video" (pressed twice): the status says so, the result and
     the take are gone from the disk, the job record points at nothing, the
     link and /kiosk/result.mp4 answer 404, and the page says so;
  6. the fake camera disconnects (disconnect=N after every start): the page
     says so in plain words.
Exit 77 (ctest: skipped) with a message when chromium, chromedriver,
selenium or zbarimg is missing.
"""
import argparse
import hashlib
import json
import os
import shutil
import signal
import socket
import subprocess
import sys
import time
import urllib.error
import urllib.request

SKIP = 77
# The observation windows grow with FACEBOOTH_TEST_TIME_SCALE (scripts/sanitize
# sets it: a sanitized faceboothd encodes its preview several times slower);
# the counts they must reach do not.
TIME_SCALE = float(os.environ.get("FACEBOOTH_TEST_TIME_SCALE") or 1)


def skip(why):
    print("SKIP: " + why)
    sys.exit(SKIP)


def free_port():
    s = socket.socket()
    s.bind(("127.0.0.1", 0))
    p = s.getsockname()[1]
    s.close()
    return p


def get_json(url):
    with urllib.request.urlopen(url, timeout=5) as r:
        return json.loads(r.read())


def fetch(url, method="GET", headers=None):
    """(status, bytes) of a request; an HTTP error status is an answer too."""
    req = urllib.request.Request(url, method=method, headers=headers or {})
    try:
        with urllib.request.urlopen(req, timeout=10) as r:
            return r.status, r.read()
    except urllib.error.HTTPError as e:
        return e.code, e.read()


def scan_qr(png_bytes, path):
    """The text of the QR code in a PNG, read by zbarimg."""
    with open(path, "wb") as f:
        f.write(png_bytes)
    out = subprocess.run(["zbarimg", "--raw", "-q", path], stdout=subprocess.PIPE, stderr=subprocess.DEVNULL)
    return out.stdout.decode().strip() if out.returncode == 0 else ""


def wait_for(what, fn, timeout, step=0.1):
    end = time.time() + timeout
    last = None
    while time.time() < end:
        try:
            last = fn()
            if last:
                return last
        except Exception as e:  # the page or daemon not there yet
            last = e
        time.sleep(step)
    raise AssertionError("timed out after %.0f s waiting for %s (last: %r)" % (timeout, what, last))


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--bin", required=True)
    ap.add_argument("--share", required=True)
    ap.add_argument("--out", required=True)
    ap.add_argument("--work", required=True)
    args = ap.parse_args()

    chromium = shutil.which("chromium")
    driver_bin = shutil.which("chromedriver")
    if not chromium or not driver_bin:
        skip("chromium or chromedriver not installed (apt install chromium chromium-driver)")
    try:
        from selenium import webdriver
        from selenium.webdriver.chrome.service import Service
        from selenium.webdriver.common.by import By
    except ImportError:
        skip("python3-selenium not installed (apt install python3-selenium)")
    if not shutil.which("zbarimg"):
        skip("zbarimg not installed (apt install zbar-tools): the QR code cannot be read back")

    shutil.rmtree(args.out, ignore_errors=True)
    os.makedirs(args.out)
    shutil.rmtree(args.work, ignore_errors=True)
    os.makedirs(args.work)
    env = dict(os.environ, FACEBOOTH_DATA_DIR=args.share)

    # A source and a target of the same face (facebooth-fixture), the target prepared.
    clips = os.path.join(args.work, "clips")
    subprocess.run([os.path.join(args.bin, "facebooth-fixture"), "pair", "--out", clips], check=True, env=env)
    prepared = os.path.join(args.work, "targets", "scene-1")
    subprocess.run([os.path.join(args.bin, "facebooth"), "prepare", os.path.join(clips, "target.mp4"), "-o", prepared],
                   check=True, env=env, stdout=subprocess.DEVNULL)
    frames_before_unplug = 240  # 8 s after every camera start
    port = free_port()
    share_port = free_port()
    config = os.path.join(args.work, "faceboothd.toml")
    with open(config, "w") as f:
        f.write("""[camera]
spec = "file:{src}?pace=real&loop=1&disconnect={n}"
[trigger]
spec = "socket:{work}/trigger.sock"
[targets]
folders = ["{target}"]
[paths]
output = "{work}/output"
state = "{work}/state"
[replay]
audio = "none"
[status]
listen = "127.0.0.1:{port}"
[share]
listen = "127.0.0.1:{share_port}"
expires_min = 0.25
""".format(src=os.path.join(clips, "source.mp4"), n=frames_before_unplug, work=args.work, target=prepared, port=port,
           share_port=share_port))
    log = open(os.path.join(args.out, "faceboothd.log"), "w")
    daemon = subprocess.Popen([os.path.join(args.bin, "faceboothd"), "--config", config], stdout=log,
                              stderr=subprocess.STDOUT, env=env)
    base = "http://127.0.0.1:%d" % port
    driver = None
    shots = []

    def shot(name):
        path = os.path.join(args.out, name + ".png")
        driver.save_screenshot(path)
        shots.append(path)
        print("screenshot %s" % path)

    try:
        wait_for("faceboothd idle", lambda: get_json(base + "/status")["state"] == "idle", 60, 0.2)
        opts = webdriver.ChromeOptions()
        opts.binary_location = chromium
        for a in ["--headless=new", "--no-sandbox", "--disable-gpu", "--disable-dev-shm-usage",
                  "--autoplay-policy=no-user-gesture-required", "--window-size=1280,860", "--hide-scrollbars"]:
            opts.add_argument(a)
        driver = webdriver.Chrome(service=Service(driver_bin), options=opts)
        driver.set_page_load_timeout(20)
        js = driver.execute_script

        # 1. The page loads.
        driver.get(base + "/kiosk")
        assert driver.title == "facebooth", driver.title
        record = driver.find_element(By.ID, "record")
        wait_for("the target's thumbnail", lambda: js(
            "const i = document.querySelector('.target img'); return i && i.complete && i.naturalWidth"), 10)
        assert js("return document.querySelectorAll('.target').length") == 1
        assert "active" in driver.find_element(By.CSS_SELECTOR, ".target").get_attribute("class")
        wait_for("state idle on the page", lambda: js("return document.body.dataset.state") == "idle", 10)
        shot("01-loaded")

        # 2. The preview shows frames (the stream decodes and changes).
        wait_for("preview frames", lambda: js("return document.getElementById('preview').naturalWidth") > 0, 15)
        canvas_hash = """
            const img = document.getElementById('preview');
            const c = document.createElement('canvas'); c.width = 64; c.height = 64;
            const g = c.getContext('2d'); g.drawImage(img, 0, 0, 64, 64);
            return Array.from(g.getImageData(0, 0, 64, 64).data).join(',');"""
        a = hashlib.sha1(js(canvas_hash).encode()).hexdigest()
        f0 = get_json(base + "/kiosk/state")["preview"]["frames"]
        window = 0.6 * TIME_SCALE
        time.sleep(window)
        b = hashlib.sha1(js(canvas_hash).encode()).hexdigest()
        f1 = get_json(base + "/kiosk/state")["preview"]["frames"]
        assert a != b, "the preview did not change in %.1f s" % window
        assert f1 >= f0 + 5, "preview frames %d -> %d in %.1f s" % (f0, f1, window)
        print("preview: %d frames in %.1f s, image changed" % (f1 - f0, window))
        # The fixture's face, frontal and 35 % of the frame wide: found, and "Ready!".
        wait_for("the face found", lambda: get_json(base + "/kiosk/state")["preview"]["hint"] == "ok", 10)
        wait_for("the hint 'Ready!'", lambda: js("return document.getElementById('hint').textContent") == "Ready!", 5)
        time.sleep(0.3)
        shot("02-preview")

        # 2b. The live composite: the toggle puts the visitor's face into the scene.
        def composite_state():
            return get_json(base + "/kiosk/state")["preview"]["composite"]
        assert composite_state()["available"] is True
        toggle = driver.find_element(By.ID, "view-toggle")
        assert toggle.text == "See yourself in the scene", toggle.text
        toggle.click()
        wait_for("composite frames", lambda: js("return document.getElementById('composite').naturalWidth") > 0, 60)
        wait_for("faces composited", lambda: composite_state()["composited"] >= 3, 60)
        assert js("return document.body.dataset.view") == "composite"
        assert js("return getComputedStyle(document.getElementById('preview')).display") == "none"
        assert js("return getComputedStyle(document.getElementById('composite')).display") == "block"
        assert not js("return document.getElementById('preview').getAttribute('src')"), "the camera stream is still open"
        assert driver.find_element(By.ID, "view-toggle").text == "Show the camera"
        size = js("const i = document.getElementById('composite'); return [i.naturalWidth, i.naturalHeight]")
        thumb = js("const i = document.querySelector('.target img'); return [i.naturalWidth, i.naturalHeight]")
        # The composite is a target frame: the thumbnail's (160 px wide) aspect.
        assert abs(size[0] / size[1] - thumb[0] / thumb[1]) < 0.02, (size, thumb)
        composite_hash = canvas_hash.replace("'preview'", "'composite'")
        c0 = composite_state()
        a = hashlib.sha1(js(composite_hash).encode()).hexdigest()
        time.sleep(1.0)
        b = hashlib.sha1(js(composite_hash).encode()).hexdigest()
        c1 = composite_state()
        assert a != b, "the composite did not change in 1 s"
        assert c1["composited"] >= c0["composited"] + 3, "composited %d -> %d in 1 s" % (c0["composited"], c1["composited"])
        assert c1["error"] == "", c1["error"]
        print("composite: %dx%d, %d composited in 1 s (%d passed through so far), image changed; "
              "ms per frame: align %.1f colour %.1f blend %.1f jpeg %.1f" %
              (size[0], size[1], c1["composited"] - c0["composited"], c1["passed_through"],
               c1["ms"]["align"], c1["ms"]["colour"], c1["ms"]["blend"], c1["ms"]["jpeg"]))
        shot("02b-composite")

        # 3. Record starts a take (the composite still shown: it follows the take's tracker).
        rec0 = composite_state()["composited"]
        record.click()
        wait_for("recording", lambda: js("return document.body.dataset.state") == "recording", 10, 0.05)
        count = wait_for("the countdown", lambda: js(
            "const c = document.getElementById('countdown'); "
            "return c.style.display === 'flex' && c.dataset.started === '1' && c.textContent"), 10, 0.05)
        assert 1 <= int(count) <= 3, "countdown %r for a 3 s take" % count
        assert record.text == "Stop", record.text
        time.sleep(0.7)
        shot("03-recording")
        assert js("return getComputedStyle(document.getElementById('composite')).display") == "block"

        # 4. Processing: the bar advances.
        wait_for("processing", lambda: js("return document.body.dataset.state") == "processing", 15, 0.05)
        seen = []

        def sample():
            v = float(js("return document.getElementById('bar').dataset.progress || 0"))
            if not seen or v != seen[-1]:
                seen.append(v)
            return js("return document.body.dataset.state") != "processing"

        shot_taken = False
        end = time.time() + 240
        while time.time() < end and not sample():
            if not shot_taken and seen and seen[-1] > 0.3:
                shot("04-processing")
                shot_taken = True
            time.sleep(0.1)
        if not shot_taken:
            shot("04-processing")
        rec1 = composite_state()["composited"]
        assert rec1 >= rec0 + 5, "composited %d -> %d over the 3 s take" % (rec0, rec1)
        print("composite while recording: %d faces composited" % (rec1 - rec0))
        rising = [v for v in seen if v > 0]
        assert len(rising) >= 2 and max(rising) > min(rising), "progress values seen: %r" % seen
        print("progress values seen while processing: %s" % ", ".join("%.2f" % v for v in seen[:12]))

        # 5. The result plays.
        wait_for("the result video", lambda: js(
            "const v = document.getElementById('result'); return v.style.display === 'block' && v.readyState >= 2"), 30)
        # It loops: add up the forward steps of currentTime, sampled every 0.1 s for 1.5 s.
        times = []
        for _ in range(16):
            times.append(js("return document.getElementById('result').currentTime"))
            time.sleep(0.1)
        played = sum(b - a for a, b in zip(times, times[1:]) if b > a)
        duration = js("return document.getElementById('result').duration")
        assert played >= 0.5, "currentTime samples %r" % times
        print("result: currentTime advanced %.2f s in 1.5 s (%.2f -> %.2f), duration %.2f s" %
              (played, times[0], times[-1], duration))
        wait_for("the take's report", lambda: js(
            "return document.getElementById('report').style.display === 'block' && "
            "document.getElementById('report-identity').textContent !== 'Checking the result…'"), 60)
        time.sleep(0.5)
        shot("05-result")
        print("report: " + js("return document.getElementById('report').innerText").replace("\n", " | "))

        # 5b. Take it home: the QR code on the screen is the link to the result.
        status = get_json(base + "/status")
        result = status["last_result"]
        take = os.path.basename(result)[:-len(".mp4")]
        with open(result, "rb") as f:
            result_sha = hashlib.sha256(f.read()).hexdigest()
        share_base = "http://127.0.0.1:%d/r/" % share_port

        def qr_link():
            loaded = js("const q = document.getElementById('share-qr'); "
                        "return q.style.display === 'block' && q.complete && q.naturalWidth > 0")
            if not loaded:
                return ""
            return scan_qr(driver.find_element(By.ID, "share-qr").screenshot_as_png,
                           os.path.join(args.out, "qr-scan.png"))

        url = wait_for("a QR code that reads as a share link", lambda: (qr_link() or "").startswith(share_base) and qr_link(), 20)
        token = url[len(share_base):]
        assert len(token) == 48 and all(c in "0123456789abcdef" for c in token), url
        code, body = fetch(url)
        assert code == 200, code
        assert hashlib.sha256(body).hexdigest() == result_sha, "the link's bytes are not the result's"
        print("share: the QR code reads %s; %d bytes, the result's (sha256 %s...)" % (url, len(body), result_sha[:12]))
        for path in ["/", "/status", "/kiosk", "/kiosk/state", "/kiosk/result.mp4", "/r/" + "0" * 48, "/r/" + token + "/"]:
            code, _ = fetch("http://127.0.0.1:%d%s" % (share_port, path))
            assert code == 404, "share listener %s: %d" % (path, code)
        assert fetch(url, method="POST")[0] == 404
        shot("05b-take-home")

        # 5c. The link expires; the page then shows a new one.
        code, live = fetch(base + "/kiosk/share?take=" + take, method="POST", headers={"X-Facebooth": "1"})
        assert code == 200, code
        live = json.loads(live)
        assert live["url"] == url, (live, url)
        t0 = time.time()
        left = live["expires_in_s"]
        assert 0 < left <= 15, left
        if left > 1.5:
            time.sleep(left - 1.5)
            assert fetch(url, method="HEAD")[0] == 200, "the link died before its time"
        wait_for("the link to expire", lambda: fetch(url, method="HEAD")[0] == 404, 10, 0.2)
        late = time.time() - t0 - left
        print("share: the link answered 404 %.2f s after its %.1f s were up" % (late, left))
        assert late < 1.5, late
        url2 = wait_for("a new QR code", lambda: (qr_link() or "").startswith(share_base) and qr_link() != url and qr_link(), 20)
        code, body = fetch(url2)
        assert code == 200 and hashlib.sha256(body).hexdigest() == result_sha, code

        # 5d. Delete my video (a second press deletes).
        delete = driver.find_element(By.ID, "delete")
        delete.click()
        assert delete.text == "Press again to delete it", delete.text
        assert os.path.exists(result), "deleted on the first press"
        delete.click()
        wait_for("the status to say the video was deleted", lambda: get_json(base + "/status")["last_deleted"] == take, 10)
        status = get_json(base + "/status")
        assert status["last_result"] == "" and status["takes_deleted"] == 1, status
        assert not os.path.exists(result), result
        assert not os.path.exists(os.path.join(args.work, "state", "takes", take + ".mp4"))
        with open(os.path.join(args.work, "state", "jobs", take + ".json")) as f:
            record = json.load(f)
        assert record["output"] == "" and record["take"] == "" and record["track"] == "", record
        assert record["deleted"]["why"] == "visitor", record
        assert fetch(url2)[0] == 404
        assert fetch(base + "/kiosk/result.mp4")[0] == 404
        wait_for("the page to say so", lambda: js("return document.getElementById('message').textContent") ==
                 "Your video was deleted.", 10)
        assert js("return getComputedStyle(document.getElementById('result')).display") == "none"
        assert not js("return document.getElementById('result').getAttribute('src')")
        shot("05d-deleted")
        print("deleted: %s (result, take and track gone; the record points at nothing; the link is 404)" % take)

        # 6. The camera disconnects: the page says so in plain words.
        wait_for("the camera error", lambda: js(
            "const e = document.getElementById('error'); return e.style.display === 'block' && e.textContent"), 30)
        text = driver.find_element(By.ID, "error").text
        assert "camera" in text.lower(), text
        assert "disconnected after %d frames" % frames_before_unplug in text, text
        # The error box and the pill come from separate status updates: on a
        # loaded machine the pill may follow a poll later (it said 'Ready' once).
        try:
            wait_for("the status pill to say No camera",
                     lambda: driver.find_element(By.ID, "state-pill").text == "No camera", 10)
        except AssertionError:
            pass  # the assert below names what the pill says
        pill = driver.find_element(By.ID, "state-pill").text
        assert pill == "No camera", "the status pill says %r under a camera error" % pill
        shot("06-camera-error")
        print("error shown: " + text.replace("\n", " | "))
    finally:
        if driver:
            driver.quit()
        daemon.send_signal(signal.SIGTERM)
        try:
            rc = daemon.wait(30)
        except subprocess.TimeoutExpired:
            daemon.kill()
            rc = daemon.wait()
        log.close()
    assert rc == 0, "faceboothd exited %d (log: %s)" % (rc, log.name)
    print("ok: %d screenshots in %s" % (len(shots), args.out))


if __name__ == "__main__":
    main()

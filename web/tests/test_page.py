"""The live page in a real browser: ustird and ustir-web (paths from $USTIRD
and $USTIR_WEB) on loopback, a tiny job submitted through the page's API,
and Debian's chromium, headless, loading the page while the job runs and
after it ends. Checks what the page shows (the job's row, S(N) points that
grow in number) and keeps a screenshot ($USTIR_WEB_ARTIFACTS/page.png)."""

import json
import os
import re
import shutil
import subprocess
import tempfile
import time
import unittest
import urllib.error
import urllib.parse
import urllib.request

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
# A drawn point of S(N) (the page's script, also in the dump, has "${" there).
SAMPLE = re.compile(r'<circle class="sample" cx="[0-9]')


def start(argv, port_file, log):
    proc = subprocess.Popen(argv, stdout=subprocess.DEVNULL, stderr=log)
    deadline = time.monotonic() + 20
    while not (os.path.exists(port_file) and open(port_file).read().strip()):
        if time.monotonic() > deadline or proc.poll() is not None:
            raise RuntimeError(f"{argv[0]} did not start; see {log.name}")
        time.sleep(0.05)
    return proc, int(open(port_file).read())


@unittest.skipIf(CHROMIUM is None, "chromium is not installed (deploy/setup.sh installs it)")
@unittest.skipIf(os.environ.get("USTIR_E2E_UNOPTIMIZED") == "1" and os.environ.get("USTIR_E2E_FORCE") != "1",
                 "engine built without optimisation (Debug): the job takes minutes")
class ThePageInABrowser(unittest.TestCase):
    def setUp(self):
        self.dir = tempfile.mkdtemp(prefix="ustir-web-")
        self.log = open(os.path.join(self.dir, "log"), "w")
        self.daemon, port = start(
            [os.environ["USTIRD"], "--listen", "127.0.0.1:0", "--port-file", os.path.join(self.dir, "port"),
             "--db", os.path.join(self.dir, "db"), "--workers", "1", "--threads", "1"],
            os.path.join(self.dir, "port"), self.log)
        self.web, web_port = start(
            [os.environ["USTIR_WEB"], "--server", f"127.0.0.1:{port}", "--listen", "127.0.0.1:0",
             "--port-file", os.path.join(self.dir, "wport")], os.path.join(self.dir, "wport"), self.log)
        self.url = f"http://127.0.0.1:{web_port}"

    def tearDown(self):
        for p in (self.web, self.daemon):
            p.terminate()
            p.wait(30)
        self.log.close()
        shutil.rmtree(self.dir, ignore_errors=True)

    def api(self, path, form=None):
        data = urllib.parse.urlencode(form).encode() if form is not None else None
        with urllib.request.urlopen(self.url + path, data=data, timeout=30) as r:
            return json.loads(r.read())

    def browse(self, query, screenshot=None):
        args = [CHROMIUM, "--headless", "--no-sandbox", "--disable-gpu", "--virtual-time-budget=3000",
                "--window-size=1000,900"]
        args += [f"--screenshot={screenshot}"] if screenshot else ["--dump-dom"]
        done = subprocess.run(args + [self.url + "/" + query], capture_output=True, text=True, timeout=120)
        return done.stdout

    def test_the_page_lists_the_job_and_its_curve_gains_points(self):
        job = self.api("/api/jobs", {"rpm": "120", "revs": "2", "particles": "80", "shape": "sphere"})["id"]
        deadline = time.monotonic() + 120
        while len(self.api(f"/api/jobs/{job}")["samples"].get("samples", [])) < 2:
            self.assertLess(time.monotonic(), deadline, "the job took no samples")
            time.sleep(0.1)
        early = self.browse(f"?job={job}")
        self.assertIn(f'id="job-{job}"', early, "the job's row")
        points_early = len(SAMPLE.findall(early))
        self.assertGreaterEqual(points_early, 2)
        while self.api(f"/api/jobs/{job}")["job"]["state"] != "JOB_STATE_DONE":
            self.assertLess(time.monotonic(), deadline, "the job did not finish")
            time.sleep(0.2)
        late = self.browse(f"?job={job}")
        # 2 revolutions at 4 samples per revolution: N = 0, 0.25, ..., 2.
        self.assertEqual(len(SAMPLE.findall(late)), 9)
        self.assertLess(points_early, 9, "the curve gained points while the page was open")
        self.assertRegex(late, r"<td[^>]*>done</td>")
        # The worker that ran it: the daemon's own first one.
        self.assertRegex(late, r'<td class="l worker">local-\d+</td>')
        self.assertIn(f"S(N) of job {job} (120 rpm, 9 samples)", late)
        # The bed at the start and the end, drawn by ustird.
        self.assertIn(f'/api/jobs/{job}/bed.svg?at=end', late)
        for at in ("start", "end"):
            with urllib.request.urlopen(f"{self.url}/api/jobs/{job}/bed.svg?at={at}", timeout=30) as r:
                self.assertEqual(r.headers.get_content_type(), "image/svg+xml")
                self.assertIn(b"</svg>", r.read())
        artifacts = os.environ.get("USTIR_WEB_ARTIFACTS", self.dir)
        os.makedirs(artifacts, exist_ok=True)
        shot = os.path.join(artifacts, "page.png")
        self.browse(f"?job={job}", screenshot=shot)
        with open(shot, "rb") as f:
            self.assertEqual(f.read(8), b"\x89PNG\r\n\x1a\n")

    def test_the_api_refuses_bad_input_with_the_daemons_reason(self):
        with self.assertRaises(urllib.error.HTTPError) as bad:
            self.api("/api/jobs", {"rpm": "-3"})
        self.assertEqual(bad.exception.code, 400)
        self.assertIn("rpm must be", bad.exception.read().decode())
        with self.assertRaises(urllib.error.HTTPError) as missing:
            self.api("/api/jobs/999")
        self.assertEqual(missing.exception.code, 404)
        with urllib.request.urlopen(self.url + "/", timeout=30) as r:
            self.assertTrue(re.search(r"<title>ustir</title>", r.read().decode()))


if __name__ == "__main__":
    unittest.main()

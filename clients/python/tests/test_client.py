"""The Python client against a real ustird (the binary named by $USTIRD):
tiny jobs of 80 equal-volume spheres in the reference tank, as the C++
end-to-end tests run them."""

import os
import shutil
import subprocess
import tempfile
import time
import unittest

import grpc

import ustir
from ustir.client import make_spec

TINY = dict(particles=80, shape="sphere", samples_per_rev=4)


@unittest.skipIf(os.environ.get("USTIR_E2E_UNOPTIMIZED") == "1" and os.environ.get("USTIR_E2E_FORCE") != "1",
                 "engine built without optimisation (Debug): each tiny job takes minutes; "
                 "run from a Release build or set USTIR_E2E_FORCE=1")
class AgainstADaemon(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        cls.dir = tempfile.mkdtemp(prefix="ustir-py-")
        port_file = os.path.join(cls.dir, "port")
        cls.log = open(os.path.join(cls.dir, "ustird.log"), "w")
        cls.daemon = subprocess.Popen(
            [os.environ["USTIRD"], "--listen", "127.0.0.1:0", "--port-file", port_file, "--db",
             os.path.join(cls.dir, "ustir.db"), "--workers", "2", "--threads", "1"],
            stdout=subprocess.DEVNULL, stderr=cls.log)
        deadline = time.monotonic() + 20
        while not (os.path.exists(port_file) and open(port_file).read().strip()):
            if time.monotonic() > deadline or cls.daemon.poll() is not None:
                raise RuntimeError("ustird did not start; see " + cls.log.name)
            time.sleep(0.05)
        cls.client = ustir.connect("127.0.0.1:" + open(port_file).read().strip())

    @classmethod
    def tearDownClass(cls):
        cls.client.close()
        cls.daemon.terminate()
        cls.daemon.wait(30)
        cls.log.close()
        shutil.rmtree(cls.dir, ignore_errors=True)

    def test_a_job_streams_every_sample_and_reads_back_what_it_streamed(self):
        job = self.client.submit(rpm=120, revs=1, snapshot_revolutions=[0], **TINY)
        streamed = list(job.watch())
        self.assertEqual(job.state, "done")
        # One revolution at 4 samples per revolution: N = 0, 0.25, ..., 1.
        self.assertEqual([s.index for s in streamed], list(range(5)))
        self.assertEqual([s.revolution for s in streamed], [0.0, 0.25, 0.5, 0.75, 1.0])
        for s in streamed:
            self.assertGreaterEqual(s.separation_index, 0.0)
            self.assertLessEqual(s.separation_index, 1.0)
            self.assertGreaterEqual(s.particles_lost, 0)
        rows = job.samples(frame=False)
        self.assertEqual([r["separation_index"] for r in rows],
                         [s.separation_index for s in streamed])
        self.assertIn(job.id, [j.id for j in self.client.jobs(state="done")])
        # Eq. (10) with s0 held: s0 as given, a and b fitted.
        held = job.fit(held_s0=0.0737)
        self.assertEqual(held.s0, 0.0737)
        self.assertEqual(held.s0_se, 0.0)
        self.assertGreater(held.b, 0.0)
        # It ran in one of the daemon's own two workers, which both list.
        self.assertIn(job.info().worker, ("local-0", "local-1"))
        workers = self.client.workers()
        self.assertEqual(sorted(w["name"] for w in workers), ["local-0", "local-1"])
        self.assertTrue(all(w["local"] and w["threads"] == 1 for w in workers))
        self.assertGreaterEqual(sum(w["jobs_taken"] for w in workers), 1)
        # The settled bed's snapshot: one centre per grain, inside the tank.
        centres = job.snapshots()[0]
        self.assertEqual(len(centres), 80)
        for x, y, z in centres:
            self.assertLess(abs(x), 0.033 + 1e-9)
            self.assertGreaterEqual(z, 0.0)

    def test_a_refused_spec_raises_naming_the_field(self):
        with self.assertRaises(ustir.UstirError) as caught:
            self.client.submit(rpm=30, particle_particle={"restitution": 1.5})
        self.assertEqual(caught.exception.code, grpc.StatusCode.INVALID_ARGUMENT)
        self.assertEqual(caught.exception.field, "particle_particle.restitution")
        with self.assertRaises(TypeError):
            make_spec(rpm=30, blade_colour="red")
        with self.assertRaises(ustir.UstirError) as missing:
            self.client.job(999999)
        self.assertEqual(missing.exception.code, grpc.StatusCode.NOT_FOUND)

    def test_a_study_pours_one_bed_for_its_speeds(self):
        study = self.client.study(rpms=[60, 120], revs=0.5, name="py", **TINY)
        self.assertEqual(study.wait(), {"done": 2, "failed": 0, "cancelled": 0})
        rows = study.table()
        self.assertEqual([r["rpm"] for r in rows], ["60", "120"])
        self.assertEqual([r["bed_reused"] for r in rows], [False, True])
        s0 = [Job.sample_list()[0].separation_index for Job in study.jobs]
        self.assertEqual(s0[0], s0[1], "both speeds start from the same settled bed")
        self.assertIn(study.id, [s.id for s in self.client.studies()])
        # Its two speeds are two combinations; the first is the reference.
        rows = self.client.compare([study])
        self.assertEqual([r["settings"] for r in rows], [{"rpm": "60"}, {"rpm": "120"}])
        self.assertEqual([r["jobs"] for r in rows], [1, 1])
        for r in rows:
            self.assertEqual(len(r["b_by_seed"]), r["fitted"])
        if rows[0]["fitted"] and rows[1]["fitted"]:
            self.assertAlmostEqual(rows[1]["b_change"], (rows[1]["b"] - rows[0]["b"]) / rows[0]["b"])
        with self.assertRaises(ustir.UstirError) as unknown:
            self.client.compare([study, 999999])
        self.assertEqual(unknown.exception.code, grpc.StatusCode.NOT_FOUND)


class Spec(unittest.TestCase):
    def test_keywords_land_in_their_fields_in_si_units(self):
        spec = make_spec(rpm=30, revs=15, particles=5000, shape="multisphere:3",
                         shaft_radius_m=0.008, samples_per_rev=2, fill="all-at-once",
                         particle_wall={"static_friction": 0.3})
        self.assertEqual(spec.rpm, 30)
        self.assertEqual(spec.revolutions, 15)
        self.assertEqual(spec.particle_count, 5000)
        self.assertEqual(spec.shape.spheres, 3)
        self.assertEqual(spec.tank.shaft_radius_m, 0.008)
        self.assertEqual(spec.analysis.samples_per_revolution, 2)
        self.assertAlmostEqual(spec.particle_wall.static_friction, 0.3)
        self.assertFalse(spec.HasField("seed"), "unset: the daemon's default")
        with self.assertRaises(ValueError):
            make_spec(shape="cube")


if __name__ == "__main__":
    unittest.main()

"""The ustir client: jobs and studies of ustird over gRPC (ustir.v1.JobService)."""

from __future__ import annotations

import dataclasses
import itertools
import re
import time
from typing import Any, Dict, Iterator, List, Mapping, Optional, Sequence, Union

import grpc

from ustir.v1 import jobs_pb2, jobs_pb2_grpc, spec_pb2, worker_pb2, worker_pb2_grpc

try:  # optional: DataFrames where pandas is installed
    import pandas as _pandas  # type: ignore
except ImportError:  # pragma: no cover - depends on the machine
    _pandas = None

try:  # optional: arrays where NumPy is installed
    import numpy as _numpy  # type: ignore
except ImportError:  # pragma: no cover
    _numpy = None

_STATES = {
    jobs_pb2.JOB_STATE_QUEUED: "queued",
    jobs_pb2.JOB_STATE_RUNNING: "running",
    jobs_pb2.JOB_STATE_DONE: "done",
    jobs_pb2.JOB_STATE_FAILED: "failed",
    jobs_pb2.JOB_STATE_CANCELLED: "cancelled",
}
_ENDED = {"done", "failed", "cancelled"}

# "points[2] (rpm=30): particle_particle.restitution must be ..." -> the field.
_FIELD = re.compile(r"^(?:points\[\d+\](?: \([^)]*\))?(?:\.spec)?: )?([a-z_][a-z0-9_]*(?:\.[a-z_][a-z0-9_]*)*) ")


class UstirError(Exception):
    """An error ustird returned: code (a grpc.StatusCode), message and, when
    the message names one, the field of the JobSpec it refused."""

    def __init__(self, code: grpc.StatusCode, message: str):
        super().__init__(f"{code.name}: {message}")
        self.code = code
        self.message = message
        m = _FIELD.match(message)
        self.field: Optional[str] = m.group(1) if m and code == grpc.StatusCode.INVALID_ARGUMENT else None


def _call(fn, *args, **kwargs):
    try:
        return fn(*args, **kwargs)
    except grpc.RpcError as e:  # every RpcError from a stub is also a grpc.Call
        raise UstirError(e.code(), e.details() or "") from None


@dataclasses.dataclass(frozen=True)
class Sample:
    """One point of the mixing curve (eqs. 7-9); times in s."""

    index: int
    revolution: float
    sim_time_s: float
    separation_index: float
    lacey_index: float
    particles_in_slab: int
    particles_lost: int
    wall_time_s: float
    recoveries: int
    max_overlap_fraction: float
    pinches: int

    @staticmethod
    def from_proto(s: jobs_pb2.Sample) -> "Sample":
        return Sample(*(getattr(s, f.name) for f in dataclasses.fields(Sample)))


@dataclasses.dataclass(frozen=True)
class Fit:
    """Eq. (10), S = s0 + a exp(-b N), with standard errors; b per revolution."""

    s0: float
    a: float
    b: float
    s0_se: float
    a_se: float
    b_se: float
    r_squared: float

    @staticmethod
    def from_proto(f: jobs_pb2.FitCoefficients) -> "Fit":
        return Fit(f.s0, f.a, f.b, f.s0_se, f.a_se, f.b_se, f.r_squared)


# --- JobSpec from keyword arguments --------------------------------------------

_ALIASES = {"particles": "particle_count", "revs": "revolutions",
            "samples_per_rev": "samples_per_revolution"}
_TOP = {f.name for f in spec_pb2.JobSpec.DESCRIPTOR.fields} - {"tank", "shape", "particle_material",
                                                             "wall_material", "particle_particle",
                                                             "particle_wall", "fill", "analysis"}
_TANK = {f.name for f in spec_pb2.TankGeometry.DESCRIPTOR.fields}
_ANALYSIS = {f.name for f in spec_pb2.AnalysisSpec.DESCRIPTOR.fields}
_CONTACTS = {"particle_particle", "particle_wall"}
_MATERIALS = {"particle_material", "wall_material"}


def _shape(text: str) -> spec_pb2.ShapeModel:
    kind, _, n = text.partition(":")
    kinds = {"sphere": spec_pb2.SHAPE_KIND_SPHERE, "ellipsoid": spec_pb2.SHAPE_KIND_ELLIPSOID,
             "multisphere": spec_pb2.SHAPE_KIND_MULTISPHERE}
    if kind not in kinds or (n and kind != "multisphere") or (n and not n.isdigit()):
        raise ValueError(f"shape: expected sphere, ellipsoid or multisphere[:N], got {text!r}")
    shape = spec_pb2.ShapeModel(kind=kinds[kind])
    if kind == "multisphere":
        shape.spheres = int(n) if n else 5
    return shape


def make_spec(**kwargs: Any) -> spec_pb2.JobSpec:
    """A JobSpec from keyword arguments named as its fields (SI units):
    rpm, revolutions (or revs), particle_count (or particles), shape
    ("sphere", "ellipsoid", "multisphere:N"), rayleigh_fraction, time_step_s,
    seed, fill ("layered", "all-at-once"), any TankGeometry field
    (tank_length_m, shaft_radius_m, blade_reach_m, blade_stagger_deg, ...),
    any AnalysisSpec field (samples_per_revolution or samples_per_rev, ...),
    and particle_particle / particle_wall / particle_material / wall_material
    as dicts of their fields. Unset fields take the daemon's defaults (the
    paper's reference scene)."""
    spec = spec_pb2.JobSpec()
    for key, value in kwargs.items():
        name = _ALIASES.get(key, key)
        if value is None:
            continue
        if name == "shape":
            spec.shape.CopyFrom(_shape(value) if isinstance(value, str) else value)
        elif name == "fill":
            spec.fill = {"layered": spec_pb2.FILL_MODE_LAYERED,
                         "all-at-once": spec_pb2.FILL_MODE_ALL_AT_ONCE}[value]
        elif name in _TOP:
            setattr(spec, name, value)
        elif name in _TANK:
            setattr(spec.tank, name, value)
        elif name in _ANALYSIS:
            target = getattr(spec.analysis, name)
            if isinstance(value, (list, tuple)):
                target.extend(value)
            else:
                setattr(spec.analysis, name, value)
        elif name in _CONTACTS or name in _MATERIALS:
            for k, v in dict(value).items():
                setattr(getattr(spec, name), k, v)
        else:
            raise TypeError(f"make_spec: no JobSpec field {key!r}")
    return spec


# --- jobs and studies -------------------------------------------------------------


class Job:
    """A job of ustird, by id; every property asks the daemon afresh."""

    def __init__(self, client: "Client", job_id: int):
        self.client = client
        self.id = job_id

    def __repr__(self) -> str:
        return f"Job({self.id})"

    def info(self) -> jobs_pb2.Job:
        return _call(self.client._stub.GetJob, jobs_pb2.JobId(id=self.id), timeout=self.client.timeout)

    @property
    def state(self) -> str:
        return _STATES.get(self.info().state, "unspecified")

    def watch(self) -> Iterator[Sample]:
        """Every sample, those already stored first, then live ones as they
        come, until the job ends (then state and info().error say how)."""
        stream = self.client._stub.WatchJob(jobs_pb2.JobId(id=self.id), metadata=self.client._metadata)
        try:
            for event in stream:
                if event.WhichOneof("event") == "sample":
                    yield Sample.from_proto(event.sample.sample)
        except grpc.RpcError as e:
            raise UstirError(e.code(), e.details() or "") from None

    def wait(self, poll_s: float = 1.0) -> str:
        """Blocks until the job has ended; returns its final state."""
        while (state := self.state) not in _ENDED:
            time.sleep(poll_s)
        return state

    def sample_list(self) -> List[Sample]:
        response = _call(self.client._stub.GetSamples, jobs_pb2.JobId(id=self.id),
                         timeout=self.client.timeout)
        return [Sample.from_proto(s) for s in response.samples]

    def samples(self, frame: Optional[bool] = None):
        """The stored samples: a pandas DataFrame (one row per sample) where
        pandas is installed (or frame=True), else a list of dicts."""
        rows = [dataclasses.asdict(s) for s in self.sample_list()]
        if frame or (frame is None and _pandas is not None):
            if _pandas is None:
                raise ImportError("samples(frame=True) needs pandas")
            return _pandas.DataFrame(rows, columns=[f.name for f in dataclasses.fields(Sample)])
        return rows

    def fit(self, held_s0: Optional[float] = None) -> Fit:
        """Eq. (10) fitted to the samples (UstirError if they do not allow it);
        with held_s0 (in [0, 1); the paper's pooled s0 is 0.0737), the fit of
        a and b with s0 held there, for runs too short to see S level off."""
        request = jobs_pb2.FitJobsRequest(ids=[self.id])
        if held_s0 is not None:
            request.held_s0 = held_s0
        response = _call(self.client._stub.FitJobs, request, timeout=self.client.timeout)
        run = response.runs[0]
        return Fit.from_proto(run.held_fit if held_s0 is not None else run.fit)

    def cancel(self) -> str:
        job = _call(self.client._stub.CancelJob, jobs_pb2.JobId(id=self.id), timeout=self.client.timeout)
        return _STATES.get(job.state, "unspecified")

    def trajectories(self) -> Dict[int, Any]:
        """Particle id -> its track, an (n, 4) array of t [s], x, y, z [m]
        (lists of tuples without NumPy)."""
        response = _call(self.client._stub.GetTrajectories, jobs_pb2.JobId(id=self.id),
                         timeout=self.client.timeout)
        out = {}
        for t in response.trajectories:
            rows = [(p.t_s, p.x_m, p.y_m, p.z_m) for p in t.points]
            out[t.particle] = _numpy.array(rows).reshape(-1, 4) if _numpy is not None else rows
        return out

    def snapshots(self) -> Dict[int, Any]:
        """Revolution -> the grain centres of the VTK snapshot taken then, an
        (n, 3) array in m (lists without NumPy)."""
        out = {}
        stream = self.client._stub.GetSnapshots(jobs_pb2.JobId(id=self.id), metadata=self.client._metadata)
        try:
            for snap in stream:
                out[snap.revolution] = _vtk_points(snap.vtk)
        except grpc.RpcError as e:
            raise UstirError(e.code(), e.details() or "") from None
        return out


def _vtk_points(text: str):
    tokens = text.split()
    try:
        at = tokens.index("POINTS")
    except ValueError:
        return _numpy.zeros((0, 3)) if _numpy is not None else []
    n = int(tokens[at + 1])
    values = [float(v) for v in tokens[at + 3:at + 3 + 3 * n]]
    if _numpy is not None:
        return _numpy.array(values).reshape(n, 3)
    return [tuple(values[3 * i:3 * i + 3]) for i in range(n)]


class Study:
    """A study of ustird: jobs at several speeds (and sweeps) from one bed per scene."""

    def __init__(self, client: "Client", study_id: int):
        self.client = client
        self.id = study_id

    def __repr__(self) -> str:
        return f"Study({self.id})"

    def info(self, held_s0: Optional[float] = None, held_s0_own: bool = False) -> jobs_pb2.Study:
        """The study with every job's fit, free and with s0 held (the paper's
        pooled 0.0737 unless held_s0 or held_s0_own says otherwise)."""
        request = jobs_pb2.GetStudyRequest(id=self.id, held_s0_own=held_s0_own)
        if held_s0 is not None:
            request.held_s0 = held_s0
        return _call(self.client._stub.GetStudy, request, timeout=self.client.timeout)

    @property
    def jobs(self) -> List[Job]:
        return [Job(self.client, j.job.id) for j in self.info().jobs]

    def wait(self, poll_s: float = 1.0) -> Dict[str, int]:
        """Blocks until every job has ended; returns the count per state."""
        while True:
            s = self.info()
            if s.queued + s.running == 0:
                return {"done": s.done, "failed": s.failed, "cancelled": s.cancelled}
            time.sleep(poll_s)

    def table(self, held_s0: Optional[float] = None) -> List[Dict[str, Any]]:
        """One row per job: its settings, state, fits and the paper's Table 2 row."""
        rows = []
        for j in self.info(held_s0=held_s0).jobs:
            row: Dict[str, Any] = {s.name: s.value for s in j.settings}
            row.update(job=j.job.id, state=_STATES.get(j.job.state, "unspecified"),
                       fit=Fit.from_proto(j.fit) if j.HasField("fit") else None,
                       held_fit=Fit.from_proto(j.held_fit) if j.HasField("held_fit") else None,
                       paper=Fit.from_proto(j.paper) if j.HasField("paper") else None,
                       bed_reused=j.bed_reused)
            rows.append(row)
        return rows

    def cancel(self) -> None:
        for job in self.jobs:
            if job.state not in _ENDED:
                try:
                    job.cancel()
                except UstirError as e:
                    if e.code != grpc.StatusCode.FAILED_PRECONDITION:
                        raise


class Client:
    """A connection to ustird. token: the bearer token it requires (if any);
    tls_ca: PEM roots to trust, for TLS."""

    def __init__(self, address: str = "127.0.0.1:50051", token: Optional[str] = None,
                 tls_ca: Optional[bytes] = None, timeout: float = 30.0):
        self.address = address
        self.timeout = timeout
        if tls_ca is not None:
            self._channel = grpc.secure_channel(address, grpc.ssl_channel_credentials(tls_ca))
        else:
            self._channel = grpc.insecure_channel(address)
        self._metadata = (("authorization", f"Bearer {token}"),) if token else None
        stub = jobs_pb2_grpc.JobServiceStub(self._channel)
        self._stub = _Authorized(stub, self._metadata) if token else stub
        workers = worker_pb2_grpc.WorkerServiceStub(self._channel)
        self._workers = _Authorized(workers, self._metadata) if token else workers

    def close(self) -> None:
        self._channel.close()

    def __enter__(self) -> "Client":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def submit(self, spec: Optional[spec_pb2.JobSpec] = None, **kwargs: Any) -> Job:
        """Queues a job: a JobSpec, or keyword arguments as make_spec takes."""
        job = _call(self._stub.SubmitJob, spec if spec is not None else make_spec(**kwargs),
                    timeout=self.timeout)
        return Job(self, job.id)

    def workers(self) -> List[Dict[str, Any]]:
        """The workers ustird heard from in the last hour, its own threads
        ("local-0", ...) first: name, host, threads, local, job (0: idle),
        jobs_taken, last_heartbeat (seconds since the epoch)."""
        r = _call(self._workers.ListWorkers, worker_pb2.ListWorkersRequest(), timeout=self.timeout)
        return [dict(name=w.identity.name, host=w.identity.host, threads=w.identity.threads,
                     local=w.local, job=w.job_id, jobs_taken=w.jobs_taken,
                     last_heartbeat=w.last_heartbeat.seconds + w.last_heartbeat.nanos * 1e-9)
                for w in r.workers]

    def job(self, job_id: int) -> Job:
        job = Job(self, job_id)
        job.info()  # NOT_FOUND now rather than later
        return job

    def jobs(self, state: Optional[str] = None) -> List[Job]:
        """Every job (of this state), oldest first."""
        by_name = {v: k for k, v in _STATES.items()}
        request = jobs_pb2.ListJobsRequest(page_size=1000)
        if state is not None:
            if state not in by_name:
                raise ValueError(f"state: expected one of {sorted(by_name)}, got {state!r}")
            request.state = by_name[state]
        out: List[Job] = []
        while True:
            response = _call(self._stub.ListJobs, request, timeout=self.timeout)
            out.extend(Job(self, j.id) for j in response.jobs)
            if not response.next_page_token:
                return out
            request.page_token = response.next_page_token

    def study(self, rpms: Sequence[float], seeds: Optional[Sequence[int]] = None, name: str = "",
              vary: Optional[Mapping[str, Sequence[Any]]] = None, **scene: Any) -> Study:
        """Queues a study: one job per point of vary's values x seeds x rpms
        (the speeds last), each scene keyword as make_spec takes. Every scene
        and seed pours one bed; its other speeds start from it."""
        dims: List[tuple] = [(k, list(v)) for k, v in (vary or {}).items()]
        for k, _ in dims:
            if k in scene or k in ("rpm", "seed"):
                raise TypeError(f"study: {k!r} is both varied and given (or use rpms=, seeds=)")
        if seeds is not None:
            dims.append(("seed", list(seeds)))
        dims.append(("rpm", list(rpms)))
        request = jobs_pb2.SubmitStudyRequest(name=name)
        for values in itertools.product(*(v for _, v in dims)):
            point = dict(zip((k for k, _ in dims), values))
            p = request.points.add()
            p.spec.CopyFrom(make_spec(**scene, **point))
            for k, v in point.items():
                p.settings.add(name=k.replace("_", "-"), value=str(v))
        study = _call(self._stub.SubmitStudy, request, timeout=self.timeout)
        return Study(self, study.id)

    def compare(self, studies: Sequence[Any], held_s0: Optional[float] = None
                ) -> List[Dict[str, Any]]:
        """Studies side by side (Study objects or ids), the first the reference:
        one row per combination of a study's settings but the seed, with b and
        a of eq. (10) with s0 held (mean and sd over the seeds), b per seed,
        grains lost, recoveries, and b_change ((b - b_ref) / b_ref) and
        b_change_se (the difference in standard errors of the two seed means),
        None where there is nothing to compare."""
        request = jobs_pb2.CompareStudiesRequest(
            ids=[s.id if isinstance(s, Study) else int(s) for s in studies])
        if held_s0 is not None:
            request.held_s0 = held_s0
        response = _call(self._stub.CompareStudies, request, timeout=self.timeout)
        rows = []
        for r in response.rows:
            c = r.combination
            fitted = c.fitted > 0
            rows.append(dict(
                study=r.study_id, name=r.study_name, settings={s.name: s.value for s in c.settings},
                jobs=c.jobs, fitted=c.fitted, seeds=list(c.seeds), b_by_seed=list(c.held_b),
                b=c.b.mean if fitted else None, b_sd=c.b.sd if fitted else None,
                a=c.a.mean if fitted else None, a_sd=c.a.sd if fitted else None,
                lost=c.lost, recoveries=c.recoveries,
                b_change=r.b_change if r.HasField("b_change") else None,
                b_change_se=r.b_change_se if r.HasField("b_change_se") else None,
                held_s0=response.held_s0))
        return rows

    def get_study(self, study_id: int) -> Study:
        study = Study(self, study_id)
        study.info()
        return study

    def studies(self) -> List[Study]:
        request = jobs_pb2.ListStudiesRequest(page_size=1000)
        out: List[Study] = []
        while True:
            response = _call(self._stub.ListStudies, request, timeout=self.timeout)
            out.extend(Study(self, s.id) for s in response.studies)
            if not response.next_page_token:
                return out
            request.page_token = response.next_page_token


class _Authorized:
    """The stub with the bearer token on every call."""

    def __init__(self, stub: Any, metadata):
        self._stub = stub
        self._metadata = metadata

    def __getattr__(self, name: str):
        method = getattr(self._stub, name)

        def call(request, **kwargs):
            kwargs.setdefault("metadata", self._metadata)
            return method(request, **kwargs)

        return call


def connect(address: str = "127.0.0.1:50051", token: Optional[str] = None,
            tls_ca: Optional[Union[bytes, str]] = None, timeout: float = 30.0) -> Client:
    """A Client for ustird at address (HOST:PORT). tls_ca: PEM bytes, or a
    path to them."""
    if isinstance(tls_ca, str):
        with open(tls_ca, "rb") as f:
            tls_ca = f.read()
    return Client(address, token=token, tls_ca=tls_ca, timeout=timeout)

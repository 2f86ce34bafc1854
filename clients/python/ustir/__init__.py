"""ustir: a Python client for ustird, the rice-mixing DEM job service.

    import ustir
    c = ustir.connect("127.0.0.1:50051")
    job = c.submit(rpm=30, revs=2, particles=400, shape="sphere")
    for sample in job.watch():
        print(sample.revolution, sample.separation_index)
    rows = job.samples()   # a pandas DataFrame where pandas is installed, else a list of dicts
    print(job.fit())       # eq. (10): s0, a, b and their standard errors

Lengths are in metres, times in seconds, speeds in rev/min, as in the
service's JobSpec (proto/ustir/v1/spec.proto). Errors the daemon returns
are raised as UstirError, which names the field it refused when there is one.
"""

from ustir.client import (
    Client,
    Fit,
    Job,
    Sample,
    Study,
    UstirError,
    connect,
)

__all__ = ["Client", "Fit", "Job", "Sample", "Study", "UstirError", "connect"]

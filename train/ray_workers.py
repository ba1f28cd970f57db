"""The trainer's rollout workers as Ray actors (`python -m train --ray ADDR`): each actor holds
one Rust simulator (`gridagent_py.SmaacSim`) on some node of the cluster, and `RaySim` gives the
learner the simulator's methods, each call a round trip. The learner (goals, replay, updates)
stays in the driver process; only the simulation moves.
"""
import os


class _SimActor:
    """A simulator on a Ray worker, in the driver's folder (relative paths resolve alike)."""

    def __init__(self, env_dir, meta_json, params, cwd):
        os.chdir(cwd)
        import gridagent_py
        self.sim = gridagent_py.SmaacSim(env_dir, meta_json, params)

    def members(self):
        """The simulator's methods, and its other attributes (read through `get`)."""
        names = [n for n in dir(self.sim) if not n.startswith("_")]
        methods = [n for n in names if callable(getattr(self.sim, n))]
        return methods, [n for n in names if n not in methods]

    def call(self, name, args, kwargs):
        return getattr(self.sim, name)(*args, **kwargs)

    def get(self, name):
        return getattr(self.sim, name)


class RaySim:
    """A `SmaacSim` in a Ray actor: its methods and attributes by name, each a round trip."""

    def __init__(self, actor):
        import ray
        self._actor = actor
        self._methods, self._attrs = ray.get(actor.members.remote())

    def __getattr__(self, name):
        import ray
        if name in self.__dict__.get("_methods", ()):
            return lambda *args, **kwargs: ray.get(self._actor.call.remote(name, args, kwargs))
        if name in self.__dict__.get("_attrs", ()):
            return ray.get(self._actor.get.remote(name))
        raise AttributeError(f"SmaacSim has no attribute {name!r}")


def connect(address):
    """Join the cluster at `address` (`local`: start one on this machine); its node count."""
    import ray
    if not ray.is_initialized():
        if address == "local":
            ray.init(include_dashboard=False, log_to_driver=False)
        else:
            ray.init(address=address, include_dashboard=False, log_to_driver=False)
    return len(ray.nodes())


def ray_sims(n, env_dir, meta_json, params):
    """`n` simulators as Ray actors, one CPU each; refused when the cluster has fewer CPUs (the
    actors beyond would wait for ever)."""
    import ray
    cpus = int(ray.cluster_resources().get("CPU", 0))
    if cpus < n:
        raise SystemExit(f"--ray: {n} rollout workers need {n} CPUs, the cluster has {cpus} (lower --workers)")
    actor = ray.remote(num_cpus=1)(_SimActor)
    return [RaySim(actor.remote(env_dir, meta_json, params, os.getcwd())) for _ in range(n)]

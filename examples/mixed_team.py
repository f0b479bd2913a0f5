"""A mixed team with two targets and lossy radios: per-group and per-target metrics,
lineage, Gamma from path statistics, and the contact log of one run."""

from kinetrack import make_scenario, simulate, simulate_run, theory
from kinetrack.analysis.contacts import contact_summary, exponential_tail, inter_contact_times

team = make_scenario(
    duration=60.0,
    n_targets=2,
    link_success=0.3,
    groups=[
        {"name": "scouts", "count": 30, "robot_speed": 4.0, "comm_radius": 6.0},
        {"name": "relays", "count": 10, "comm_radius": 20.0, "robot_motion": "rendezvous"},
    ],
)
runs = simulate(team, replicates=4, seed=1)
print(runs[["error", "error_scouts", "error_relays", "error_target_0", "hops_mean"]].mean())

base = simulate(make_scenario(duration=60.0), replicates=4, seed=1)
print(theory.compare_gamma(base)[["gamma_measured", "gamma_paths"]].mean())

log = simulate_run(team, seed=1, contacts=True).contacts
print(contact_summary(log))
print(exponential_tail(inter_contact_times(log, "gap")["time"]))

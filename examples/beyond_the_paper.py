"""Two studies beyond the paper, run small and analysed in Python: how lossy links thin
encounters, and where heading to a meeting point helps."""

import kinetrack
from kinetrack.analysis.links import link_loss_check
from kinetrack.analysis.paired import helpful_range, paired_effect
from kinetrack.studies import get_study, load_contacts, run_study

if __name__ == "__main__":
    # The bundled study with 3 replicates (its fingerprint says so; a re-run resumes).
    links = get_study("link-loss").with_replicates(3)
    run_study(links, "runs/link-loss", workers=2, progress=False)
    check = link_loss_check(
        kinetrack.load_results("runs/link-loss"), load_contacts("runs/link-loss")
    )
    print(check[["n_robots", "link_success", "rate_predicted", "rate_measured", "aoi"]])

    meet = get_study("rendezvous").with_replicates(3)  # reuses the runs of the bash block
    runs = run_study(meet, "runs/rendezvous", workers=2, progress=False)
    effects = paired_effect(
        runs, "robot_motion", "crw", "rendezvous", ("target_speed", "n_robots", "coverage")
    )
    print(effects[["target_speed", "coverage", "difference", "lower", "upper"]])
    print(helpful_range(effects, "coverage", ("target_speed",)))

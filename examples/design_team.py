"""Design a team for a target error: place a design on the regime map, then search by
simulation for the smallest team that reaches the target with 90% confidence."""

from kinetrack import make_scenario
from kinetrack.design.diagnose import diagnose
from kinetrack.design.inverse import design

scenario = make_scenario(n_robots=20, arena_side=150.0)
diagnosis = diagnose(scenario)
print(
    f"Lambda = {diagnosis.coverage:.3f}, X = {diagnosis.staleness:.3f}: "
    f"{diagnosis.limit}-limited ({diagnosis.reason})"
)
for item in diagnosis.interventions[:3]:
    print(f"  {item.name}: predicted error {item.predicted_error:.3f}")

result = design(scenario, target_error=0.25, vary="n_robots", replicates=6)
print(result.message)
for row in result.simulations:
    print(f"  N = {row['value']:g}: error {row['error']:.3f}, 90% bound {row['upper']:.3f}")

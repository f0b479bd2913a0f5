"""Design a team for a target error: place a design on the regime map, then search by
simulation for the smallest team that reaches the target, with a 90% interval."""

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

result = design(scenario, target_error=0.25, vary="n_robots", replicates=6, max_runs=400)
print(result.message)
low, high = result.interval or (float("nan"), float("nan"))
print(f"answer {result.confirmed_value:g}, 90% interval {low:g}-{high:g}, {result.runs} runs")
for row in result.simulations:
    fitted = "" if row["fitted"] is None else f", fitted {row['fitted']:.3f}"
    print(f"  N = {row['value']:g}: {row['runs']} runs, mean error {row['error']:.3f}{fitted}")

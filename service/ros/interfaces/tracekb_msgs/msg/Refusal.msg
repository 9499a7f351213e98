# A goal the skill gate (<ns>_gated) refused, published on ~refused: the action's namespace,
# the gated goal's id, the NEEM action it is recorded as, is_feasible's truth ("false", or
# "unknown" under the policy "refuse"), the policy, the reason (also the goal's status text)
# and the explanation JSON.
string action_ns
string goal_id
string action
string truth
string policy
string reason
string explanation

# D4.2 §6.5.1, figures 6.7 to 6.13: symbolic reasoning for verification, as the report tells it.
# A canister is detected, the tactile verification says the gripper holds nothing (a
# Free_graspable fluent in the current state), so the grasp is feasible; once that fluent is
# retracted the reasoner, working under the open-world assumption, can no longer decide.
# Run it: .venv/bin/tracekb check rules/scenarios/figures-6.7-6.13.yaml
name: Grasp feasibility in context (D4.2 figures 6.7-6.13)
ontologies: [../../ontology/tracebot-process.ttl]
rules: [../tracebot-process.swrl]
steps:
  - name: "figure 6.7: the detected canister"
    tell: "[has_type(tracebot:scn1FrG_Canister, tracebot:'Canister'), is_object(tracebot:scn1FrG_Canister)]"

  - name: "figure 6.8: tactile verification, nothing in the gripper"
    tell: >-
      [has_type(tracebot:scn1FrG_Fluent, tracebot:'StateFluent'),
       about(tracebot:scn1FrG_Fluent, tracebot:scn1FrG_Canister),
       has_fluent_type(tracebot:scn1FrG_Fluent, "Free_graspable"),
       has_truth_value(tracebot:scn1FrG_Fluent, 'true'^^xsd:boolean)]

  - name: "figure 6.9: the fluent is part of the current state"
    tell: "has_fluent(tracebot:'CurrentState', tracebot:scn1FrG_Fluent)"

  - name: "before the grasp is told, nothing is known of it"
    ask: "is_feasible(tracebot:scn1FrG_Grab)"
    expect: unknown

  - name: "figure 6.10: the grasp action with the canister as its parameter"
    tell: >-
      [has_type(tracebot:scn1FrG_Grab, tracebot:'PlanStep'),
       triple(tracebot:scn1FrG_Grab, dul:executesTask, tracebot:scn1FrG_GrabTask),
       has_type(tracebot:scn1FrG_GrabTask, soma:'Grasping'),
       has_parameter(tracebot:scn1FrG_Grab, tracebot:scn1FrG_Canister)]

  - name: "figure 6.11: the current state fulfils the grasp's precondition"
    id: feasible
    ask: "is_feasible(tracebot:scn1FrG_Grab)"
    expect: true
    rules: ["Precondition:Grasping"]

  - name: "figure 6.12: the tactile information is retracted"
    untell: >-
      [has_fluent(tracebot:'CurrentState', tracebot:scn1FrG_Fluent),
       has_truth_value(tracebot:scn1FrG_Fluent, 'true'^^xsd:boolean)]

  - name: "figure 6.13: open world, so the feasibility is undecided, not false"
    ask: "is_feasible(tracebot:scn1FrG_Grab)"
    expect: unknown
    rules: ["Precondition:Grasping"]

  - name: "the audit trail still knows what was believed at figure 6.11"
    ask: "is_feasible(tracebot:scn1FrG_Grab)"
    as_of: {after: feasible}
    expect: true
    rules: ["Precondition:Grasping"]

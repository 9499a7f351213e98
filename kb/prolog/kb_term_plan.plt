/*  Tests of kb_term_plan.pl: an execution checked against its plan.
*/
:- use_module(library(plunit)).
:- use_module(kb_api).
:- use_module(kb_syntax, [op(_, _, _)]).

:- begin_tests(kb_term_plan).

:- include('kb_testing.plt').

%  The plan p: 1 locate the object, 2 plan (produces the pose), 3 reach
%  (takes the pose and the object).  Its parameters are named "obj" and
%  "pose", as the actions record them.

plan :-
    fresh,
    tell("[triple(p, tracebot:hasPlanPosition, q1), triple(p, tracebot:hasPlanPosition, q2), triple(p, tracebot:hasPlanPosition, q3),
           triple(q1, tracebot:hasStepPosition, 1), triple(q1, tracebot:hasTaskType, tracebot:'Locate'), triple(q1, tracebot:passesParameter, obj),
           triple(q2, tracebot:hasStepPosition, 2), triple(q2, tracebot:hasTaskType, tracebot:'Plan'), triple(q2, tracebot:producesParameter, pose),
           triple(q3, tracebot:hasStepPosition, 3), triple(q3, tracebot:hasTaskType, tracebot:'Reach'),
           triple(q3, tracebot:passesParameter, pose), triple(q3, tracebot:passesParameter, obj),
           triple(obj, tracebot:hasParameterName, \"obj\"), triple(pose, tracebot:hasParameterName, \"pose\"),
           triple(tracebot:'FineReach', rdfs:subClassOf, tracebot:'Reach'),
           has_type(tracebot:is_successful, owl:'DatatypeProperty')]").

%  step(+E, +A, +Class, +Begin, +End, +Inputs, +Outputs): the step A of
%  E, as a traced action records it (End `none`: still running).

step(E, A, Class, Begin, End, Inputs, Outputs) :-
    format(string(T), "[has_subevent(~w, ~w), executes_task(~w, t_~w), has_type(t_~w, tracebot:'~w'), event_interval(~w, ~w, _)]",
           [E, A, A, A, A, Class, A, Begin]),
    tell(T),
    (   End == none -> true ; format(string(U), "event_interval(~w, _, ~w)", [A, End]), tell(U) ),
    forall(member(N=V, Inputs), param(A, input, N, V)),
    forall(member(N=V, Outputs), param(A, output, N, V)).

param(A, Dir, Name, Value) :-
    ( Dir == input -> P = 'tracebot:hasInputParameter' ; P = 'tracebot:hasOutputParameter' ),
    format(string(T), "[triple(~w, ~w, ~w_~w_~w), triple(~w_~w_~w, tracebot:has_param_id, \"~w\"), triple(~w_~w_~w, dul:hasDataValue, \"~w\")]",
           [A, P, A, Dir, Name, A, Dir, Name, Name, A, Dir, Name, Value]),
    tell(T).

ended(E) :-
    format(string(T), "event_interval(~w, 0, 100)", [E]),
    tell(T).

succeeded(A) :-
    format(string(T), "action_succeeded(~w)", [A]),
    tell(T).

%  A conforming execution: the three steps in order, the pose and the
%  object passed on.

conforming :-
    plan,
    tell("event_interval(e, 0, _)"),
    step(e, a1, 'Locate', 10, 11, [obj="c1"], []),
    step(e, a2, 'Plan', 12, 13, [], [pose="p1"]),
    step(e, a3, 'Reach', 14, 15, [pose="p1", obj="c1"], []),
    maplist(succeeded, [a1, a2, a3]).

test(a_conforming_execution_conforms) :-
    conforming,
    ended(e),
    ask("plan_conforms(e, p)", true),
    ask("plan_step_skipped(e, p, _)", false),
    ask("plan_step_repeated(e, p, _)", false),
    ask("plan_step_out_of_order(e, p, _)", false),
    ask("plan_parameter_not_flowed(e, p, _, _)", false),
    ask("plan_succeeded(e, p)", true).
test(an_open_execution_leaves_what_may_still_come_unknown) :-
    plan,
    tell("event_interval(e, 0, _)"),
    step(e, a1, 'Locate', 10, 11, [obj="c1"], []),
    step(e, a2, 'Plan', 12, 13, [], [pose="p1"]),
    ask("plan_step_skipped(e, p, q1)", false),
    ask("plan_step_skipped(e, p, q3)", unknown),
    ask("plan_step_repeated(e, p, q1)", unknown),
    ask("plan_conforms(e, p)", unknown),
    explained("plan_conforms(e, p)", unknown, Because),
    findall(Text, ( member(Item, Because), get_dict(item, Item, Text) ), Texts),
    assertion(memberchk("undecided(step(q3), [skipped, repeated, out_of_order, not_flowed(obj), not_flowed(pose)])", Texts)),
    assertion(( member(M, Because), get_dict(missing, M, "ended(e)") )),
    ask("plan_succeeded(e, p)", unknown).
test(an_ended_execution_without_a_step_skipped_it) :-
    plan,
    step(e, a1, 'Locate', 10, 11, [obj="c1"], []),
    step(e, a3, 'Reach', 14, 15, [pose="p1", obj="c1"], []),
    maplist(succeeded, [a1, a3]),
    ended(e),
    values("plan_step_skipped(e, p, Pos)", 'Pos', Skipped),
    assertion(Skipped == [q2]),
    ask("plan_conforms(e, p)", false),
    ask("plan_succeeded(e, p)", false),
    % nothing produced the pose the reach took
    ask("plan_parameter_not_flowed(e, p, q3, pose)", true),
    ask("plan_parameter_not_flowed(e, p, q3, obj)", false).
test(closed_sub_events_make_an_execution_complete) :-
    plan,
    step(e, a1, 'Locate', 10, 11, [obj="c1"], []),
    ask("plan_step_skipped(e, p, q2)", unknown),
    tell("closed(triple(e, dul:hasConstituent, _))"),
    ask("plan_step_skipped(e, p, q2)", true).
test(a_second_step_of_the_same_task_repeats_it) :-
    conforming,
    step(e, a1b, 'Locate', 11.5, 11.8, [obj="c1"], []),
    ended(e),
    ask("plan_step_repeated(e, p, q1)", true),
    ask("plan_step_repeated(e, p, q2)", false),
    ask("plan_conforms(e, p)", false).
test(a_subclass_of_the_task_executes_the_position) :-
    plan,
    step(e, a1, 'Locate', 10, 11, [obj="c1"], []),
    step(e, a2, 'Plan', 12, 13, [], [pose="p1"]),
    step(e, a3, 'FineReach', 14, 15, [pose="p1", obj="c1"], []),
    ended(e),
    ask("plan_step_skipped(e, p, q3)", false).
test(steps_out_of_order) :-
    plan,
    step(e, a1, 'Locate', 12, 13, [obj="c1"], []),
    step(e, a2, 'Plan', 10, 11, [], [pose="p1"]),
    step(e, a3, 'Reach', 14, 15, [pose="p1", obj="c1"], []),
    ended(e),
    ask("plan_step_out_of_order(e, p, q1)", true),
    ask("plan_step_out_of_order(e, p, q2)", true),
    ask("plan_step_out_of_order(e, p, q3)", false),
    explained("plan_step_out_of_order(e, p, q1)", true, Because),
    assertion(( member(Item, Because), get_dict(item, Item, Text), sub_string(Text, _, _, _, "inversion") )),
    ask("plan_conforms(e, p)", false).
test(a_step_without_a_time_leaves_the_order_unknown) :-
    plan,
    step(e, a1, 'Locate', 10, 11, [obj="c1"], []),
    tell("[has_subevent(e, a2), executes_task(a2, t_a2), has_type(t_a2, tracebot:'Plan')]"),
    step(e, a3, 'Reach', 14, 15, [pose="p1", obj="c1"], []),
    ended(e),
    ask("plan_step_out_of_order(e, p, q1)", unknown),
    ask("plan_step_out_of_order(e, p, q2)", unknown),
    ask("plan_conforms(e, p)", unknown).
test(a_told_order_stands_in_for_a_missing_time) :-
    plan,
    step(e, a1, 'Locate', 10, 11, [obj="c1"], []),
    tell("[has_subevent(e, a2), executes_task(a2, t_a2), has_type(t_a2, tracebot:'Plan')]"),
    param(a2, output, pose, "p1"),
    step(e, a3, 'Reach', 14, 15, [pose="p1", obj="c1"], []),
    ended(e),
    tell("[triple(a2, tracebot:follows, a1), triple(a2, dul:precedes, a3)]"),
    ask("plan_step_out_of_order(e, p, q2)", false),
    untell("triple(a2, dul:precedes, a3)"),
    tell("triple(a3, dul:precedes, a2)"),
    ask("plan_step_out_of_order(e, p, q2)", true),
    ask("plan_step_out_of_order(e, p, q3)", true),
    ask("plan_step_out_of_order(e, p, q1)", false).
test(a_parameter_not_from_its_producer) :-
    plan,
    step(e, a1, 'Locate', 10, 11, [obj="c1"], []),
    step(e, a2, 'Plan', 12, 13, [], [pose="p1"]),
    step(e, a3, 'Reach', 14, 15, [pose="p9", obj="c1"], []),
    ended(e),
    ask("plan_parameter_not_flowed(e, p, q3, pose)", true),
    explained("plan_parameter_not_flowed(e, p, q3, pose)", true, Because),
    assertion(( member(Item, Because), get_dict(item, Item, Text), sub_string(Text, _, _, _, "expected(\"p1\"") )),
    values("plan_parameter_not_flowed(e, p, Pos, Param)", 'Param', Params),
    assertion(Params == [pose]),
    ask("plan_conforms(e, p)", false).
test(a_parameter_flows_from_the_first_step_to_take_it) :-
    plan,
    step(e, a1, 'Locate', 10, 11, [obj="c1"], []),
    step(e, a2, 'Plan', 12, 13, [], [pose="p1"]),
    step(e, a3, 'Reach', 14, 15, [pose="p1", obj="c2"], []),
    ended(e),
    ask("plan_parameter_not_flowed(e, p, q1, obj)", false),
    ask("plan_parameter_not_flowed(e, p, q3, obj)", true).
test(a_parameter_flows_from_the_executing_action) :-
    plan,
    param(e, input, obj, "c2"),
    step(e, a1, 'Locate', 10, 11, [obj="c1"], []),
    ended(e),
    ask("plan_parameter_not_flowed(e, p, q1, obj)", true),
    ask("plan_parameter_not_flowed(e, p, q1, pose)", false).
test(a_running_producer_leaves_the_flow_unknown) :-
    plan,
    step(e, a1, 'Locate', 10, 11, [obj="c1"], []),
    step(e, a2, 'Plan', 12, none, [], []),
    step(e, a3, 'Reach', 14, none, [obj="c1"], []),
    ask("plan_parameter_not_flowed(e, p, q3, pose)", unknown).
test(a_finished_step_that_took_no_parameter) :-
    plan,
    step(e, a1, 'Locate', 10, 11, [], []),
    ended(e),
    ask("plan_parameter_not_flowed(e, p, q1, obj)", true).
test(a_told_link_names_the_position) :-
    plan,
    step(e, a1, 'Locate', 10, 11, [obj="c1"], []),
    step(e, x, 'Other', 12, 13, [], [pose="p1"]),
    tell("triple(x, tracebot:executesPlanPosition, q2)"),
    step(e, a3, 'Reach', 14, 15, [pose="p1", obj="c1"], []),
    ended(e),
    ask("plan_step_skipped(e, p, q2)", false),
    ask("plan_conforms(e, p)", true).
test(a_failed_step_fails_the_plan) :-
    conforming,
    ended(e),
    untell("action_succeeded(a2)"),
    ask("plan_succeeded(e, p)", unknown),
    tell("action_failed(a2)"),
    ask("plan_succeeded(e, p)", false),
    explained("plan_succeeded(e, p)", false, Because),
    assertion(( member(Item, Because), get_dict(item, Item, Text), sub_string(Text, _, _, _, "ExecutionState_Failed") )).
test(a_verdict_decides_before_the_execution_state) :-
    conforming,
    ended(e),
    tell("triple(a3, tracebot:is_successful, false)"),
    ask("plan_succeeded(e, p)", false).
test(a_retry_that_succeeded_succeeds) :-
    conforming,
    untell("action_succeeded(a1)"),
    tell("action_failed(a1)"),
    step(e, a1b, 'Locate', 11.5, 11.8, [obj="c1"], []),
    succeeded(a1b),
    ended(e),
    ask("plan_succeeded(e, p)", true),
    ask("plan_step_repeated(e, p, q1)", true).
test(a_position_of_another_plan_is_unknown) :-
    conforming,
    ended(e),
    ask("plan_step_skipped(e, p, q9)", unknown).
test(an_unknown_plan_is_unknown) :-
    conforming,
    ended(e),
    ask("plan_conforms(e, nothing)", unknown).
test(every_plan_when_the_plan_is_unbound) :-
    conforming,
    ended(e),
    values("plan_conforms(e, P)", 'P', Plans),
    assertion(Plans == [p]).
test(plans_not_known_leave_an_unbound_plan_unknown) :-
    fresh,
    ask("plan_conforms(e, _)", unknown),
    conforming,
    ended(e),
    ask("plan_conforms(e, _)", true),
    ask("plan_step_skipped(e, p, _)", false),
    ask("plan_step_skipped(e, _, _)", unknown).
test(the_execution_must_be_given) :-
    plan,
    refusal("plan_conforms(_, p)", Type),
    assertion(Type == instantiation_error).
test(the_whitelist_allows_them) :-
    kb_whitelist:check_goal(plan_conforms(e, p)),
    kb_whitelist:check_goal(plan_parameter_not_flowed(e, p, _, _)),
    kb_whitelist:check_goal(plan_succeeded(e, p)).

:- end_tests(kb_term_plan).

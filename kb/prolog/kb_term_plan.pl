/*  TraceKB: an executed episode checked against its plan.
*/
:- module(kb_term_plan,
          [ plan_analysis/4           % +Execution, +Plan, +Ctx, -Analysis
          ]).
:- use_module(library(lists)).
:- use_module(library(apply)).
:- use_module(library(error)).
:- use_module(library(pairs)).
:- use_module(library(solution_sequences)).
:- use_module(kb_terms, [same_value/2]).
:- use_module(kb_model, [iri/2]).
:- use_module(kb_expand).
:- use_module(kb_ctx, [with_scope/3, universal/1]).
:- use_module(kb_facts, [closed_in_scope/6]).
:- use_module(kb_scope, [event_bounds/4]).
:- use_module(kb_memo, [memo/5]).
:- use_module(kb_eval, [eval/3, exists_truth/4]).

goal_expansion(G0, G) :- kb_goal_expansion(G0, G).

/** <module> Plans: an execution checked against the plan it follows

The plan terms of QUERY_LANGUAGE.md section 6.1 as a term file.  A plan
(dul:Plan) has positions (tracebot:hasPlanPosition), each with a number
(tracebot:hasStepPosition), the task class its step executes
(tracebot:hasTaskType), the parameters it receives
(tracebot:passesParameter) and those it produces for later positions
(tracebot:producesParameter); a parameter is an individual such as
tracebot:Insertable, recorded under its name (tracebot:hasParameterName).

An execution (an episode, or an action) has its steps as its direct
sub-events (dul:hasConstituent).  A step executes a position when it is
told so (tracebot:executesPlanPosition), otherwise by its task: the i-th
untold step (by begin time) whose task is of a position's task class
executes the i-th untold position of that class, and steps beyond the
last such position repeat it.  Other sub-events (verifications) are not
steps.

The execution is *complete* when it has ended (its interval has an end;
a traced episode's end is told last) or its sub-events are told closed;
only then does an absent step count as skipped.  Every term is
three-valued with an explanation:

  - plan_step_skipped(E, P, Pos): no step executes Pos;
  - plan_step_repeated(E, P, Pos): more than one does;
  - plan_step_out_of_order(E, P, Pos): the first step of Pos began
    before the first step of an earlier position or after that of a
    later one (by begin times, else by a told dul:precedes,
    dul:follows or tracebot:follows);
  - plan_parameter_not_flowed(E, P, Pos, Param): a step of Pos took as
    Param (its input parameter of that name) something else than its
    source gave: the output Param of the latest earlier position that
    produces it, else the execution's own input Param, else what the
    first position to take Param took;
  - plan_conforms(E, P): none of the above;
  - plan_succeeded(E, P): every position was executed and its last step
    succeeded (its is_successful verdict, else its execution state).

E must be bound (an instantiation error otherwise); the others enumerate.
*/

:- multifile
    kb_eval:term_goal/2,
    kb_eval:term_eval/3.

kb_eval:term_goal(plan_conforms(_, _), []).
kb_eval:term_goal(plan_succeeded(_, _), []).
kb_eval:term_goal(plan_step_skipped(_, _, _), []).
kb_eval:term_goal(plan_step_repeated(_, _, _), []).
kb_eval:term_goal(plan_step_out_of_order(_, _, _), []).
kb_eval:term_goal(plan_parameter_not_flowed(_, _, _, _), []).

kb_eval:term_eval(plan_conforms(E, P), C, R) :-
    plan_term(E, P, C, conforms, R).
kb_eval:term_eval(plan_succeeded(E, P), C, R) :-
    plan_term(E, P, C, succeeded, R).
kb_eval:term_eval(plan_step_skipped(E, P, Pos), C, R) :-
    plan_term(E, P, C, position_term(skipped, Pos), R).
kb_eval:term_eval(plan_step_repeated(E, P, Pos), C, R) :-
    plan_term(E, P, C, position_term(repeated, Pos), R).
kb_eval:term_eval(plan_step_out_of_order(E, P, Pos), C, R) :-
    plan_term(E, P, C, position_term(out_of_order, Pos), R).
kb_eval:term_eval(plan_parameter_not_flowed(E, P, Pos, Param), C, R) :-
    plan_term(E, P, C, position_term(not_flowed(Param), Pos), R).

%  plan_term(+E, ?Plan, +Ctx, :Goal, -Result): Goal's results, called as
%  call(Goal, Analysis, Ctx1, Result), for E against Plan; an unbound
%  Plan is each individual with plan positions, and then one unknown
%  result stands for the plans not known.  The record is read in any
%  valid-time scope (Ctx1), as event_interval/3 reads an interval.

:- meta_predicate plan_term(+, ?, +, 3, -).

plan_term(E, _, _, _, _) :-
    var(E),
    !,
    instantiation_error(E).
plan_term(E, Plan, C0, Goal, R) :-
    with_scope(C0, any, C),
    iri(tracebot:hasPlanPosition, HasPos),
    (   nonvar(Plan)
    ->  plan_analysis(E, Plan, C, An),
        call(Goal, An, C, R)
    ;   distinct(Plan, fact(triple(Plan, HasPos, _), C)),
        plan_analysis(E, Plan, C, An),
        call(Goal, An, C, R)
    ;   universal(I),
        R = r(unknown, I, [missing(triple(_, HasPos, _))])
    ).

%  position_term(+Kind, ?Pos, +An, +Ctx, -Result): the deviation Kind's
%  results for Pos, a position of the plan (each, when Pos is unbound);
%  for a bound Pos the plan does not list, unknown.

position_term(Kind, Pos, An, C, R) :-
    An = analysis(_, Plan, Positions, _, _),
    (   var(Pos)
    ->  member(pos(_, Pos, _, _, _), Positions),
        check(Kind, An, Pos, C, R)
    ;   memberchk(pos(_, Pos, _, _, _), Positions)
    ->  check(Kind, An, Pos, C, R)
    ;   universal(I),
        iri(tracebot:hasPlanPosition, HasPos),
        R = r(unknown, I, [missing(triple(Plan, HasPos, Pos))])
    ).

check(skipped, An, Pos, _, R) :-
    skipped(An, Pos, R).
check(repeated, An, Pos, _, R) :-
    repeated(An, Pos, R).
check(out_of_order, An, Pos, C, R) :-
    out_of_order(An, Pos, C, R).
check(not_flowed(Param), An, Pos, C, R) :-
    not_flowed(An, Pos, Param, C, R).

%! plan_analysis(+Execution, +Plan, +Ctx, -Analysis) is det.
%
%  Analysis is `analysis(E, Plan, Positions, Completeness, Matches)`:
%  the plan's positions `pos(N, Pos, TaskClass, Passes, Produces)` in
%  order, `ended(T)`, `closed` or `open`, and for each position
%  `Pos-Steps`, its steps `step(Begin, Action, End)` by begin time (an
%  unknown time is `inf`).  Computed once per ask.

plan_analysis(E, Plan, C, An) :-
    memo(plan_analysis(E, Plan), C, An0, analyse(E, Plan, C, An0), An),
    !.

analyse(E, Plan, C, analysis(E, Plan, Positions, Completeness, Matches)) :-
    plan_positions(Plan, C, Positions),
    completeness(E, C, Completeness),
    execution_steps(E, C, Steps),
    match(Positions, Steps, C, Matches).

%  Facts true in the context (stored or entailed), each once.

fact(G, C) :-
    eval(G, C, r(true, _, _)).

values(S, P, C, Os) :-
    findall(O, distinct(O, fact(triple(S, P, O), C)), Os0),
    sort(Os0, Os).

plan_positions(Plan, C, Positions) :-
    iri(tracebot:hasPlanPosition, HasPos),
    values(Plan, HasPos, C, Poss),
    convlist(plan_position(C), Poss, Positions0),
    msort(Positions0, Positions).

plan_position(C, Pos, pos(N, Pos, Class, Passes, Produces)) :-
    iri(tracebot:hasStepPosition, HasN),
    iri(tracebot:hasTaskType, HasTask),
    iri(tracebot:passesParameter, HasPass),
    iri(tracebot:producesParameter, HasProd),
    once(fact(triple(Pos, HasN, N), C)),
    number(N),
    (   once(fact(triple(Pos, HasTask, Class0), C)) -> Class = Class0 ; Class = none ),
    values(Pos, HasPass, C, Passes),
    values(Pos, HasProd, C, Produces).

completeness(E, C, ended(T)) :-
    event_bounds(E, C, _, T),
    number(T),
    !.
completeness(E, C, closed) :-
    iri(dul:hasConstituent, HasC),
    closed_in_scope(E, HasC, C, _, _, _),
    !.
completeness(_, _, open).

complete(analysis(_, _, _, Completeness, _)) :-
    Completeness \== open.

execution_steps(E, C, Steps) :-
    iri(dul:hasConstituent, HasC),
    values(E, HasC, C, As),
    maplist(step(C), As, Steps).

step(C, A, step(B, A, U)) :-
    (   event_bounds(A, C, B0, U0), number(B0) -> B = B0 ; B = inf ),
    (   number(U0) -> U = U0 ; U = inf ).

%  Matching steps to positions: told links first, then by task class.

match(Positions, Steps, C, Matches) :-
    iri(tracebot:executesPlanPosition, Executes),
    findall(Pos-S, ( member(S, Steps), S = step(_, A, _),
                     fact(triple(A, Executes, Pos), C),
                     memberchk(pos(_, Pos, _, _, _), Positions) ), Told0),
    sort(Told0, Told),
    pairs_values(Told, Linked),
    subtract(Steps, Linked, Untold),
    findall(K, ( member(pos(_, _, K, _, _), Positions), K \== none ), Ks0),
    sort(Ks0, Ks),
    foldl(match_class(Positions, Untold, Told, C), Ks, Told, Pairs),
    maplist(position_steps(Pairs), Positions, Matches).

match_class(Positions, Untold, Told, C, K, Pairs0, Pairs) :-
    iri(dul:executesTask, ExecTask),
    iri(rdf:type, Type),
    include(executes_class(ExecTask, Type, K, C), Untold, Cands0),
    msort(Cands0, Cands),
    findall(Pos, ( member(pos(_, Pos, K, _, _), Positions), \+ memberchk(Pos-_, Told) ), Free0),
    (   Free0 == []
    ->  findall(Pos, member(pos(_, Pos, K, _, _), Positions), All),
        last(All, Last),
        Free = [Last]
    ;   Free = Free0
    ),
    ordinal(Cands, Free, Assigned),
    append(Pairs0, Assigned, Pairs).

executes_class(ExecTask, Type, K, C, step(_, A, _)) :-
    once(( fact(triple(A, ExecTask, T), C), fact(triple(T, Type, K), C) )).

ordinal([], _, []).
ordinal([S|Ss], [Pos], [Pos-S|Ps]) :-
    !,
    ordinal(Ss, [Pos], Ps).
ordinal([S|Ss], [Pos|Free], [Pos-S|Ps]) :-
    ordinal(Ss, Free, Ps).

position_steps(Pairs, pos(_, Pos, _, _, _), Pos-Steps) :-
    findall(S, member(Pos-S, Pairs), Steps0),
    msort(Steps0, Steps).

steps_of(analysis(_, _, _, _, Matches), Pos, Steps) :-
    memberchk(Pos-Steps, Matches).

actions(Steps, As) :-
    findall(A, member(step(_, A, _), Steps), As).

%  The result when Pos has no step: Complete's verdict, else unknown.

not_executed(An, Pos, Complete, r(T, I, S)) :-
    universal(I),
    (   complete(An)
    ->  T = Complete, An = analysis(E, _, _, How, _),
        S = [plan_step(Pos, not_executed), execution(E, How)]
    ;   T = unknown, An = analysis(E, _, _, _, _),
        S = [missing(executes_plan_position(_, Pos)), missing(ended(E))]
    ).

%  Skipped, repeated

skipped(An, Pos, R) :-
    steps_of(An, Pos, Steps),
    (   Steps == []
    ->  not_executed(An, Pos, true, R)
    ;   universal(I),
        actions(Steps, As),
        R = r(false, I, [plan_step(Pos, executed_by(As))])
    ).

repeated(An, Pos, r(T, I, S)) :-
    steps_of(An, Pos, Steps),
    actions(Steps, As),
    universal(I),
    (   As = [_, _|_]
    ->  T = true, S = [plan_step(Pos, executed_by(As))]
    ;   complete(An)
    ->  T = false, An = analysis(E, _, _, How, _),
        S = [plan_step(Pos, executed_by(As)), execution(E, How)]
    ;   T = unknown, An = analysis(E, _, _, _, _),
        (   As == [] -> Step = not_executed ; Step = executed_by(As) ),
        S = [plan_step(Pos, Step), missing(ended(E))]
    ).

%  Out of order: the first step of Pos against the first step of every
%  other executed position.

out_of_order(An, Pos, C, R) :-
    steps_of(An, Pos, Steps),
    (   Steps = [First|_]
    ->  order_result(An, Pos, First, C, R)
    ;   not_executed(An, Pos, false, R)
    ).

order_result(An, Pos, step(B, A, _), C, r(T, I, S)) :-
    An = analysis(E, _, Positions, How, Matches),
    memberchk(pos(N, Pos, _, _, _), Positions),
    findall(Item, ( member(pos(NQ, Q, _, _, _), Positions), Q \== Pos,
                    memberchk(Q-[step(BQ, AQ, _)|_], Matches),
                    order_item(s(N, Pos, A, B), s(NQ, Q, AQ, BQ), C, Item) ), Items),
    universal(I),
    (   include(inversion, Items, Inv), Inv \== []
    ->  T = true, S = Inv
    ;   include(unknown_order, Items, Unk), Unk \== []
    ->  T = unknown, S = Unk
    ;   complete(An)
    ->  T = false, S = [in_order(step(N, Pos, A, began(B))), execution(E, How)]
    ;   T = unknown, S = [in_order(step(N, Pos, A, began(B))), missing(ended(E))]
    ).

%  order_item(+Step, +Other, +Ctx, -Item): an inversion of the two first
%  steps (the lower position's began later), or what is missing to order
%  them; fails when they are in order.

order_item(s(N, Pos, A, B), s(NQ, Q, AQ, BQ), C, Item) :-
    began(A, B, AQ, BQ, C, Rel),
    (   Rel == unknown
    ->  ( B == inf -> X = A ; X = AQ ),
        Item = missing(event_interval(X, _, _))
    ;   NQ < N, Rel == before
    ->  Item = inversion(step(NQ, Q, AQ, began(BQ)), step(N, Pos, A, began(B)))
    ;   NQ > N, Rel == after
    ->  Item = inversion(step(N, Pos, A, began(B)), step(NQ, Q, AQ, began(BQ)))
    ).

%  began(+A, +B, +AQ, +BQ, +Ctx, -Rel): A began `before`, `after` or at
%  the `same` time as AQ, by their begin times; when one is not known, by
%  a told order (dul:precedes, dul:follows, tracebot:follows); else
%  `unknown`.

began(_, B, _, BQ, _, Rel) :-
    number(B),
    number(BQ),
    !,
    compare(Order, B, BQ),
    order_rel(Order, Rel).
began(A, _, AQ, _, C, Rel) :-
    (   told_before(A, AQ, C) -> Rel = before
    ;   told_before(AQ, A, C) -> Rel = after
    ;   Rel = unknown
    ).

order_rel(<, before).
order_rel(>, after).
order_rel(=, same).

told_before(X, Y, C) :-
    iri(dul:precedes, Precedes),
    iri(dul:follows, Follows),
    iri(tracebot:follows, Right),
    (   fact(holds(X, Precedes, Y), C)
    ;   fact(holds(Y, Follows, X), C)
    ;   fact(holds(Y, Right, X), C)
    ),
    !.

inversion(inversion(_, _)).
unknown_order(missing(_)).

%  Parameters: each step of Pos against the source of Param.

not_flowed(An, Pos, Param, C, R) :-
    An = analysis(_, _, Positions, _, _),
    memberchk(pos(_, Pos, _, Passes, _), Positions),
    (   var(Param)
    ->  member(Param, Passes),
        flow_of(An, Pos, Param, C, R)
    ;   memberchk(Param, Passes)
    ->  flow_of(An, Pos, Param, C, R)
    ;   universal(I),
        R = r(false, I, [plan_step(Pos, does_not_take(Param))])
    ).

flow_of(An, Pos, Param, C, R) :-
    steps_of(An, Pos, Steps),
    (   Steps == []
    ->  not_executed(An, Pos, false, R)
    ;   source(An, Pos, Param, C, Source),
        maplist(flow(Pos, Param, Source, C), Steps, Flows),
        flow_result(Flows, R)
    ).

%  source(+An, +Pos, +Param, +Ctx, -Source): `value(V, From)`, `none(Why)`
%  (there is nothing to flow from) or `unknown(Missing)`.

source(An, Pos, Param, C, Source) :-
    An = analysis(E, _, Positions, _, _),
    memberchk(pos(N, Pos, _, _, _), Positions),
    (   findall(NQ-Q, ( member(pos(NQ, Q, _, _, Produces), Positions), NQ < N,
                        memberchk(Param, Produces) ), Producers),
        last(Producers, _-Producer)
    ->  produced(An, Producer, Param, C, Source)
    ;   parameter(E, input, Param, C, V)
    ->  Source = value(V, input_of(E))
    ;   first_taken(An, Param, C, Source)
    ).

produced(An, Q, Param, C, Source) :-
    steps_of(An, Q, Steps),
    (   last(Steps, step(_, A, U))
    ->  (   parameter(A, output, Param, C, V)
        ->  Source = value(V, output_of(Q, A))
        ;   U \== inf
        ->  Source = none(no_output(Q, A, Param))
        ;   Source = unknown(missing(output(A, Param)))
        )
    ;   complete(An)
    ->  Source = none(not_executed(Q))
    ;   Source = unknown(missing(executes_plan_position(_, Q)))
    ).

%  Without a producer or the execution's own input, the first position
%  to take Param (by number) fixes its value.

first_taken(An, Param, C, Source) :-
    An = analysis(_, _, Positions, _, Matches),
    (   member(pos(_, P0, _, Passes, _), Positions),
        memberchk(Param, Passes),
        memberchk(P0-[step(_, A0, _)|_], Matches),
        parameter(A0, input, Param, C, V)
    ->  Source = value(V, first_taken_by(P0, A0))
    ;   Source = unknown(missing(parameter(Param)))
    ).

%  parameter(+Action, +Direction, +Param, +Ctx, -Value): the value of the
%  action's input (output) parameter named as Param is.

parameter(A, Dir, Param, C, V) :-
    iri(tracebot:hasParameterName, HasName),
    iri(tracebot:has_param_id, HasId),
    iri(dul:hasDataValue, HasValue),
    direction(Dir, HasP),
    once(fact(triple(Param, HasName, Name), C)),
    once(( fact(triple(A, HasP, P), C),
           fact(triple(P, HasId, Name), C),
           fact(triple(P, HasValue, V), C) )).

direction(input, P) :- iri(tracebot:hasInputParameter, P).
direction(output, P) :- iri(tracebot:hasOutputParameter, P).

flow(Pos, Param, Source, C, step(_, A, U), Flow) :-
    (   parameter(A, input, Param, C, V)
    ->  took(Source, Pos, Param, A, V, Flow)
    ;   U \== inf
    ->  Flow = true(not_taken(step(Pos, A), Param))
    ;   Flow = unknown(missing(input(A, Param)))
    ).

took(value(V0, From), Pos, Param, A, V, Flow) :-
    (   same_value(V, V0)
    ->  Flow = false(flowed(step(Pos, A), Param, V, From))
    ;   Flow = true(not_flowed(step(Pos, A), Param, took(V), expected(V0, From)))
    ).
took(none(Why), Pos, Param, A, V, true(not_flowed(step(Pos, A), Param, took(V), nothing_to_flow(Why)))).
took(unknown(Missing), _, _, _, _, unknown(Missing)).

flow_result(Flows, r(T, I, S)) :-
    universal(I),
    (   findall(X, member(true(X), Flows), S0), S0 \== []
    ->  T = true, S = S0
    ;   findall(X, member(unknown(X), Flows), S0), S0 \== []
    ->  T = unknown, S = S0
    ;   T = false, findall(X, member(false(X), Flows), S)
    ).

%  plan_conforms: no deviation true, each decided.

conforms(An, C, r(T, I, S)) :-
    An = analysis(_, Plan, Positions, _, _),
    universal(I),
    (   Positions == []
    ->  T = unknown,
        iri(tracebot:hasPlanPosition, HasPos),
        S = [missing(triple(Plan, HasPos, _))]
    ;   findall(D-T0-S0, deviation(An, C, D, r(T0, _, S0)), Ds),
        conform_result(Ds, Plan, T, S)
    ).

deviation(An, C, D, R) :-
    An = analysis(_, _, Positions, _, _),
    member(pos(_, Pos, _, _, _), Positions),
    (   D = skipped(Pos), skipped(An, Pos, R)
    ;   D = repeated(Pos), repeated(An, Pos, R)
    ;   D = out_of_order(Pos), out_of_order(An, Pos, C, R)
    ;   D = not_flowed(Pos, Param), not_flowed(An, Pos, Param, C, R)
    ).

conform_result(Ds, _, false, S) :-
    findall(deviation(D, Items), member(D-true-Items, Ds), S),
    S \== [],
    !.
conform_result(Ds, _, unknown, S) :-
    findall(D-Items, member(D-unknown-Items, Ds), Undecided),
    Undecided \== [],
    !,
    findall(Pos, ( member(D-_, Undecided), arg(1, D, Pos) ), Poss0),
    list_to_set(Poss0, Poss),
    maplist(undecided_step(Undecided), Poss, Steps),
    findall(M, ( member(_-Items, Undecided), member(M, Items), M = missing(_) ), Ms0),
    list_to_set(Ms0, Ms),
    append(Steps, Ms, S).
conform_result(_, Plan, true, [conforms(Plan)]).

%  The undecided deviations of one position, by kind: skipped,
%  repeated, out_of_order, not_flowed(Param).

undecided_step(Undecided, Pos, undecided(step(Pos), Kinds)) :-
    findall(Kind, ( member(D-_, Undecided), arg(1, D, Pos), deviation_kind(D, Kind) ), Kinds).

deviation_kind(not_flowed(_, Param), not_flowed(Param)) :- !.
deviation_kind(D, Kind) :-
    functor(D, Kind, _).

%  plan_succeeded: the last step of every position succeeded.

succeeded(An, C, r(T, I, S)) :-
    An = analysis(_, Plan, Positions, _, _),
    universal(I),
    (   Positions == []
    ->  T = unknown,
        iri(tracebot:hasPlanPosition, HasPos),
        S = [missing(triple(Plan, HasPos, _))]
    ;   findall(T0-S0, ( member(pos(_, Pos, _, _, _), Positions),
                         step_outcome(An, Pos, C, T0, S0) ), Outcomes),
        outcome_result(Outcomes, T, S)
    ).

step_outcome(An, Pos, C, T, S) :-
    steps_of(An, Pos, Steps),
    (   last(Steps, step(_, A, _))
    ->  action_outcome(A, C, T, S0),
        S = [plan_step(Pos, last_executed_by(A))|S0]
    ;   not_executed(An, Pos, false, r(T, _, S))
    ).

%  A step's success: its is_successful verdict when decided, else the
%  execution state its executor reported.

action_outcome(A, C, T, S) :-
    exists_truth(is_successful(A), C, T0, S0),
    T0 \== unknown,
    !,
    T = T0,
    S = [verdict(is_successful(A), T0)|S0].
action_outcome(A, C, T, S) :-
    iri(soma:hasExecutionState, HasState),
    iri(soma:'ExecutionState_Succeeded', Succeeded),
    iri(soma:'ExecutionState_Failed', Failed),
    (   fact(triple(A, HasState, Succeeded), C)
    ->  T = true, S = [action_status(A, Succeeded)]
    ;   fact(triple(A, HasState, Failed), C)
    ->  T = false, S = [action_status(A, Failed)]
    ;   T = unknown, S = [missing(action_status(A, _))]
    ).

outcome_result(Outcomes, T, S) :-
    (   findall(X, member(false-X, Outcomes), Fs), Fs \== []
    ->  T = false, append(Fs, S)
    ;   findall(X, member(unknown-X, Outcomes), Us), Us \== []
    ->  T = unknown, append(Us, S)
    ;   T = true, pairs_values(Outcomes, Ss), append(Ss, S)
    ).

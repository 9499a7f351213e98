/*  TraceKB: reading episodes (NEEMs) out of the store.
*/
:- module(kb_neem,
          [ neem_reply/2,             % +Request, -Reply
            episode/2,                % ?Episode, +View
            owned_nodes/3,            % +Episode, +View, -Nodes
            episode_summary/3,        % +View, +Episode, -Summary
            episode_end/3             % +Episode, +View, -End
          ]).
:- use_module(library(lists)).
:- use_module(library(apply)).
:- use_module(library(ordsets)).
:- use_module(library(aggregate)).
:- use_module(library(rbtrees)).
:- use_module(kb_terms).
:- use_module(kb_store).
:- use_module(kb_model).
:- use_module(kb_scope, [time_value/2]).

/** <module> Episodes and their sub-graphs

An episode (a NEEM) is an individual of soma:Episode (or a sub-class)
with its actions below it through dul:hasConstituent.  Its *owned* nodes
are the episode, every event reachable from it through dul:hasConstituent,
and what those events own one step further: their tasks
(dul:executesTask), time intervals (dul:hasTimeInterval), parameters
(tracebot:hasInputParameter, tracebot:hasOutputParameter,
dul:hasParameter) and the run's world state (tracebot:hasWorldState,
with its context), the roles the tasks define (dul:isTaskOf), and the
fluents of that world state (tracebot:has_fluent).  The
episode's facts are every fact about an owned node, plus the type, label
and roles (rdf:type, rdfs:label, dul:hasRole) of each participant
(dul:hasParticipant) and of each object an action takes as its parameter
(tracebot:has_parameter, what has_parameter/2 tells): a participant such
as a canister is world knowledge shared by episodes, so the rest of what
is known about it is not part of the NEEM.

Requests (kb_api's `neem(Request)`), in a view `none` (now), Unix
seconds (as of then) or `latest` (now, with the archived episodes that are
loaded, kb_archive.pl):

  - exists(Episode, AsOf): whether Episode is an episode;
  - summary(Episode, AsOf): its entry in the list of episodes;
  - episodes(AsOf): every episode with its label, interval, exception
    and counts of actions, outcomes and verifications;
  - facts(Episode, AsOf): the episode's facts (see fact_row/3 for their
    encoding), its owned nodes (numbers, like IRIs in facts), and the super-properties of each predicate and the
    super-classes of each class the facts type something with (the
    `p*` and `o*` of KnowRob's triple documents).
*/

%! neem_reply(+Request, -Reply:dict) is det.

neem_reply(episodes(AsOf), _{episodes: Episodes}) :-
    view(AsOf, View),
    findall(E, episode(E, View), Es0),
    sort(Es0, Es),
    maplist(episode_summary(View), Es, Episodes).
neem_reply(summary(E, AsOf), Reply) :-
    view(AsOf, View),
    (   episode(E, View)
    ->  episode_summary(View, E, Summary),
        Reply = _{found: true, summary: Summary}
    ;   Reply = _{found: false}
    ).
neem_reply(exists(E, AsOf), _{exists: Exists}) :-
    view(AsOf, View),
    (   episode(E, View) -> Exists = true ; Exists = false ).
neem_reply(facts(E, AsOf), Reply) :-
    view(AsOf, View),
    (   episode(E, View)
    ->  owned_nodes(E, View, Nodes),
        episode_facts(Nodes, View, Facts),
        supers(Facts, View, Props, Classes),
        setup_call_cleanup(
            iri_table(Nodes, Facts, IRIs),
            ( maplist(fact_row, Facts, Rows),
              maplist(iri_index, Nodes, NodeRows) ),
            retractall(iri_index(_, _))),
        Reply = _{found: true, iris: IRIs, nodes: NodeRows, facts: Rows,
                  properties: Props, classes: Classes}
    ;   Reply = _{found: false}
    ).

%! episode(?Episode, +View) is nondet.
%
%  Episode is an individual of soma:Episode (or a sub-class) in View.

episode(E, View) :-
    iri(rdf:type, Type),
    iri(soma:'Episode', Episode),
    subclass_of(C, Episode, View),
    stored(pos, E, Type, C, _, _, _, View).

%  Events below the episode, breadth first, each once (a red-black tree
%  of the events seen keeps this linear in the size of the episode).

events(E, View, Events) :-
    iri(dul:hasConstituent, HasC),
    rb_new(Seen0),
    rb_insert_new(Seen0, E, true, Seen1),
    walk([E], HasC, View, Seen1, Seen),
    rb_keys(Seen, Events).

walk([], _, _, Seen, Seen) :- !.
walk(Frontier, HasC, View, Seen0, Seen) :-
    findall(Y, ( member(X, Frontier), stored(pos, X, HasC, Y, _, _, _, View), atom(Y) ), Ys0),
    sort(Ys0, Ys),
    foldl(add_new, Ys, New-Seen0, []-Seen1),
    walk(New, HasC, View, Seen1, Seen).

add_new(Y, New0-Seen0, New-Seen) :-
    (   rb_insert_new(Seen0, Y, true, Seen1)
    ->  New0 = [Y|New], Seen = Seen1
    ;   New0 = New, Seen = Seen0
    ).

owned_property(dul:executesTask).
owned_property(dul:hasTimeInterval).
owned_property(tracebot:hasInputParameter).
owned_property(tracebot:hasOutputParameter).
owned_property(dul:hasParameter).
owned_property(tracebot:hasWorldState).

%! owned_nodes(+Episode, +View, -Nodes:list) is det.
%
%  The episode's owned nodes in View (the module header), sorted.

owned_nodes(E, View, Nodes) :-
    events(E, View, Events),
    findall(P, ( owned_property(P0), iri(P0, P) ), Ps),
    findall(O, ( member(X, Events), member(P, Ps),
                 stored(pos, X, P, O, _, _, _, View), atom(O) ), Owned),
    iri(dul:isTaskOf, TaskOf),
    iri(dul:executesTask, Executes),
    findall(R, ( member(X, Events), stored(pos, X, Executes, T, _, _, _, View),
                 stored(pos, T, TaskOf, R, _, _, _, View), atom(R) ), Roles),
    iri(tracebot:hasWorldState, HasState),
    iri(tracebot:has_fluent, HasFluent),
    findall(F, ( member(X, Events), stored(pos, X, HasState, S, _, _, _, View),
                 stored(pos, S, HasFluent, F, _, _, _, View), atom(F) ), Fluents),
    append([Events, Owned, Roles, Fluents], Nodes0),
    sort(Nodes0, Nodes).

participant_link(dul:hasParticipant).
participant_link(tracebot:has_parameter).

participant_property(rdf:type).
participant_property(rdfs:label).
participant_property(dul:hasRole).

episode_facts(Nodes, View, Facts) :-
    findall(f(S, P, O, Si, Un),
            ( member(S, Nodes), stored(pos, S, P, O, Si, Un, _, View) ),
            Own),
    findall(L, ( participant_link(L0), iri(L0, L) ), Links),
    findall(X, ( member(S, Nodes), member(L, Links),
                 stored(pos, S, L, X, _, _, _, View), atom(X) ), Xs0),
    sort(Xs0, Xs1),
    ord_subtract(Xs1, Nodes, Xs),
    findall(P, ( participant_property(P0), iri(P0, P) ), PPs),
    findall(f(X, P, O, Si, Un),
            ( member(X, Xs), member(P, PPs), stored(pos, X, P, O, Si, Un, _, View) ),
            Theirs),
    append(Own, Theirs, Facts).

supers(Facts, View, Props, Classes) :-
    findall(P, member(f(_, P, _, _, _), Facts), Ps0),
    sort(Ps0, Ps),
    maplist(super_properties(View), Ps, Props),
    iri(rdf:type, Type),
    findall(C, ( member(f(_, Type, C, _, _), Facts), atom(C) ), Cs0),
    sort(Cs0, Cs),
    maplist(super_classes(View), Cs, Classes).

super_properties(View, P, [P, Supers]) :-
    findall(S, subproperty_of(P, S, View), Supers0),
    sort(Supers0, Supers).

super_classes(View, C, [C, Supers]) :-
    findall(S, subclass_of(C, S, View), Supers0),
    sort(Supers0, Supers).

%  Facts cross the bridge with their IRIs numbered: each IRI is written
%  once, in `iris`, and a fact is [S, P, O] or [S, P, O, Since, Until]
%  where S and P are numbers, O is a number for an IRI and [Value] for a
%  literal.  Writing a 100-character IRI costs as much as 30 numbers.

%  The numbering is a thread-local table, so the lookups are hashed
%  (first-argument index on the atom) and concurrent requests are apart.

:- thread_local iri_index/2.

iri_table(Nodes, Facts, IRIs) :-
    retractall(iri_index(_, _)),
    findall(X, ( member(f(S, P, O, _, _), Facts), ( X = S ; X = P ; atom(O), X = O ) ), Xs0),
    append(Nodes, Xs0, Xs1),
    sort(Xs1, IRIs),
    foldl(number_iri, IRIs, 0, _).

number_iri(X, I, I1) :-
    assertz(iri_index(X, I)),
    I1 is I + 1.

fact_row(f(S, P, O, Si, Un), Row) :-
    iri_index(S, SI),
    iri_index(P, PI),
    (   atom(O) -> iri_index(O, OJ) ; value_json(O, J), OJ = [J] ),
    (   Si =:= 0, Un =:= inf
    ->  Row = [SI, PI, OJ]
    ;   time_json(Si, SiJ),
        time_json(Un, UnJ),
        Row = [SI, PI, OJ, SiJ, UnJ]
    ).

time_json(T, "inf") :- number(T), T =:= inf, !.
time_json(T, T).

%! episode_summary(+View, +Episode, -Summary:dict) is det.
%
%  The episode's entry in the list of episodes.

episode_summary(View, E, Summary) :-
    events(E, View, Events0),
    selectchk(E, Events0, Actions),
    length(Actions, NActions),
    iri(soma:hasExecutionState, HasState),
    iri(soma:'ExecutionState_Succeeded', Succeeded),
    iri(soma:'ExecutionState_Failed', Failed),
    count_with(Actions, HasState, Succeeded, View, NSucceeded),
    count_with(Actions, HasState, Failed, View, NFailed),
    iri(rdf:type, Type),
    iri(tracebot:'Verify', Verify),
    count_with(Actions, Type, Verify, View, NVerifications),
    iri(tracebot:hasVerificationResult, HasResult),
    include(refuted(HasResult, View), Actions, Refuted),
    length(Refuted, NRefuted),
    include(confirmed(HasResult, View), Actions, Confirmed),
    length(Confirmed, NConfirmed),
    iri(rdfs:label, Label),
    optional_value(E, Label, View, LabelJ),
    interval(E, View, Begin, End),
    iri(tracebot:hasException, HasExc),
    optional_value(E, HasExc, View, Exception),
    Summary = _{iri: E, label: LabelJ, begin: Begin, end: End, exception: Exception,
                actions: NActions, succeeded: NSucceeded, failed: NFailed,
                verifications: NVerifications, verifications_passed: NConfirmed,
                verifications_failed: NRefuted}.

count_with(Xs, P, O, View, N) :-
    aggregate_all(count, ( member(X, Xs), once(stored(pos, X, P, O, _, _, _, View)) ), N).

refuted(HasResult, View, A) :-
    stored(pos, A, HasResult, V, _, _, _, View),
    false_literal(V),
    !.

false_literal('^^'(false, _)).
false_literal(false).

confirmed(HasResult, View, A) :-
    stored(pos, A, HasResult, V, _, _, _, View),
    true_literal(V),
    !.

true_literal('^^'(true, _)).
true_literal(true).

optional_value(S, P, View, J) :-
    (   stored(pos, S, P, O, _, _, _, View)
    ->  value_json(O, J)
    ;   J = null
    ).

%! episode_end(+Episode, +View, -End) is det.
%
%  The end of Episode's interval in Unix seconds, `null` while open.

episode_end(E, View, End) :-
    interval(E, View, _, End).

interval(E, View, Begin, End) :-
    iri(dul:hasTimeInterval, HasI),
    iri(soma:hasIntervalBegin, HasB),
    iri(soma:hasIntervalEnd, HasE),
    (   stored(pos, E, HasI, I, _, _, _, View)
    ->  endpoint(I, HasB, View, Begin),
        endpoint(I, HasE, View, End)
    ;   Begin = null, End = null
    ).

endpoint(I, P, View, T) :-
    (   stored(pos, I, P, T0, _, _, _, View), time_value(T0, T1)
    ->  T = T1
    ;   T = null
    ).

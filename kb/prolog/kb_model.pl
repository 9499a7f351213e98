/*  TraceKB: RDFS terminology and the DUL/SOMA activity model.
*/
:- module(kb_model,
          [ subclass_of/3,            % ?Sub, ?Super, +View
            subproperty_of/3,         % ?Sub, ?Super, +View
            model_definition/2,       % ?Head, -Body
            model_head/1,             % ?Head
            ask_only_head/1,          % ?Head
            iri/2                     % +PrefixedName, -IRI
          ]).
:- use_module(library(lists)).
:- use_module(library(apply)).
:- use_module(library(ordsets)).
:- use_module(kb_terms).
:- use_module(kb_store).

%  iri(+Prefixed, -IRI) with a constant argument is expanded when this
%  file is compiled: subclass_of/3 is called for every type question.

goal_expansion(iri(Prefixed, IRI), IRI = Full) :-
    ground(Prefixed),
    catch(expand_resource(Prefixed, Full), _, fail).

/** <module> Terminology closure and the activity vocabulary

subclass_of/3 and subproperty_of/3 are the reflexive-transitive closures
of `rdfs:subClassOf` and `rdfs:subPropertyOf` as believed in a view.  They
are computed from the stored facts at query time, so telling or untelling
a terminology triple takes effect at once and as-of queries see the
terminology as it was.  The walks keep a visited set: real ontologies
contain cycles (TraceBot's Grab and Grasp are subclasses of each other).

model_definition/2 maps the KnowRob activity predicates onto DUL/SOMA
triples exactly as KnowRob 1.x does; kb_call and kb_project both use it.
*/

%! iri(+Prefixed, -IRI) is det.

iri(Term, IRI) :-
    expand_resource(Term, IRI).

%! subclass_of(?Sub, ?Super, +View) is nondet.

subclass_of(Sub, Super, View) :-
    iri(rdfs:subClassOf, P),
    rel_closure(P, Sub, Super, View).

%! subproperty_of(?Sub, ?Super, +View) is nondet.

subproperty_of(Sub, Super, View) :-
    iri(rdfs:subPropertyOf, P),
    rel_closure(P, Sub, Super, View).

rel_closure(P, X, Y, View) :-
    nonvar(X),
    !,
    reachable(up, P, X, View, All),
    member(Y, All).
rel_closure(P, X, Y, View) :-
    nonvar(Y),
    !,
    reachable(down, P, Y, View, All),
    member(X, All).
rel_closure(P, X, Y, View) :-
    distinct(X, stored(pos, X, P, _, _, _, _, View)),
    rel_closure(P, X, Y, View).

%  Closures in the view `now` are cached until the terminology changes;
%  as-of views are computed afresh.

:- dynamic closure_cache/5.           % Generation, P, Direction, From, All

reachable(Dir, P, X, now, All) :-
    !,
    terminology_generation(G),
    (   closure_cache(G, P, Dir, X, All0)
    ->  All = All0
    ;   walk(Dir, P, [X], [X], now, All),
        cache_closure(G, P, Dir, X, All)
    ).
reachable(Dir, P, X, View, All) :-
    walk(Dir, P, [X], [X], View, All).

cache_closure(G, P, Dir, X, All) :-
    (   closure_cache(G0, _, _, _, _), G0 \== G
    ->  retractall(closure_cache(_, _, _, _, _))
    ;   true
    ),
    (   predicate_property(closure_cache(_, _, _, _, _), number_of_clauses(N)),
        N > 100000
    ->  retractall(closure_cache(_, _, _, _, _))
    ;   true
    ),
    assertz(closure_cache(G, P, Dir, X, All)).

walk(_, _, [], Visited, _, Visited) :- !.
walk(Dir, P, Frontier, Visited0, View, Visited) :-
    findall(N, (member(F, Frontier), step(Dir, P, F, N, View)), Ns0),
    sort(Ns0, Ns),
    ord_subtract(Ns, Visited0, New),
    ord_union(Visited0, New, Visited1),
    walk(Dir, P, New, Visited1, View, Visited).

step(up, P, X, Y, View) :-
    stored(pos, X, P, Y, _, _, _, View),
    atom(Y).
step(down, P, Y, X, View) :-
    stored(pos, X, P, Y, _, _, _, View),
    atom(X).

%! model_definition(?Head, -Body) is nondet.
%
%  Body is the triple-level meaning of an activity-model Head.

model_definition(Head, Body) :-
    model_definition_(Head, Body).

%! model_head(?Head) is nondet.

model_head(Head) :-
    model_definition_(Head, _).

:- dynamic model_definition_/2.

model_source(is_episode(E),          has_type(E, soma:'Episode')).
model_source(is_action(A),           has_type(A, dul:'Action')).
model_source(is_task(T),             has_type(T, dul:'Task')).
model_source(is_event(E),            has_type(E, dul:'Event')).
model_source(is_object(O),           has_type(O, dul:'Object')).
model_source(is_agent(A),            has_type(A, dul:'Agent')).
model_source(is_situation(S),        has_type(S, dul:'Situation')).
model_source(is_setting_for(S, X),   triple(S, dul:isSettingFor, X)).
model_source(executes_task(A, T),    triple(A, dul:executesTask, T)).
model_source(has_participant(E, O),  triple(E, dul:hasParticipant, O)).
model_source(has_role(O, R),         triple(O, dul:hasRole, R)).
model_source(is_performed_by(A, Ag), triple(A, dul:isPerformedBy, Ag)).
model_source(has_subevent(E, S),     triple(E, dul:hasConstituent, S)).
model_source(action_status(A, S),    triple(A, soma:hasExecutionState, S)).
model_source(action_succeeded(A),
             triple(A, soma:hasExecutionState, soma:'ExecutionState_Succeeded')).
model_source(action_failed(A),
             triple(A, soma:hasExecutionState, soma:'ExecutionState_Failed')).
model_source(has_region(E, R),       triple(E, dul:hasRegion, R)).
model_source(has_quality(E, Q),      triple(E, dul:hasQuality, Q)).
model_source(satisfies(S, D),        triple(S, dul:satisfies, D)).
%  TraceBot's parameter property, which its ontology's rules read (DUL's
%  hasParameter relates a Concept to a Parameter, not an action to one).
model_source(has_parameter(A, P),    triple(A, tracebot:has_parameter, P)).
model_source(instance_of(X, C),      has_type(X, C)).
%  TraceBot's world state (QUERY_LANGUAGE.md section 2), with the names of
%  TraceBotOntology.owl: a state's fluents, what a fluent is about, its
%  type and truth value.
model_source(has_fluent(S, F),       triple(S, tracebot:has_fluent, F)).
model_source(about(F, X),            triple(F, tracebot:about, X)).
model_source(has_fluent_type(F, T),  triple(F, tracebot:has_fluent_type, T)).
model_source(has_truth_value(F, V),  triple(F, tracebot:has_truth_value, V)).
%  A state is a pre- (post-)condition of an action when a transition via
%  the action goes from (to) it: TraceBotOntology.owl's GrabTransition is
%  `from` a GrabPrecondition, `to` a GrabPostcondition, `viaAction` a Grab.
%  holds/3 reads viaAction as the inverse of has_transition.
model_source(precondition_of(S, A),
             (holds(A, tracebot:has_transition, T), triple(T, tracebot:from, S))).
model_source(postcondition_of(S, A),
             (holds(A, tracebot:has_transition, T), triple(T, tracebot:to, S))).

%! ask_only_head(?Head) is nondet.
%
%  Head is answered but not projected: its body relates the arguments
%  through an individual (the transition) that a projection would have
%  to invent.

ask_only_head(precondition_of(_, _)).
ask_only_head(postcondition_of(_, _)).

load_model :-
    retractall(model_definition_(_, _)),
    forall(model_source(Head, Body0),
           ( expand_term_iris(Body0, Body),
             assertz(model_definition_(Head, Body)) )).

:- initialization(load_model).

/*  TraceKB: the DUL/SOMA activity model and new_iri/1,2.
*/
:- module(kb_term_activity,
          [ model_definition/2,       % ?Head, -Body
            ask_only_head/1           % ?Head
          ]).
:- use_module(library(lists)).
:- use_module(library(apply)).
:- use_module(library(error)).
:- use_module(library(random)).
:- use_module(kb_terms, [expand_term_iris/2]).
:- use_module(kb_store, [stored/8]).
:- use_module(kb_ctx, [universal/1]).
:- use_module(kb_eval, [eval/3]).

/** <module> The activity model: KnowRob's NEEM vocabulary

The DUL/SOMA activity predicates of QUERY_LANGUAGE.md section 2
(`is_action/1`, `executes_task/2`, `has_participant/2`, ...), TraceBot's
world state (`has_fluent/2`, `about/2`, ...) and `new_iri/1,2`, as a
term file.  Each predicate means a triple-level query, exactly as
KnowRob 1.x maps it (model_source/2 below); kb_call evaluates that query
and kb_project (kb_project.pl) projects it, both through
model_definition/2.  new_iri/1,2 mint a fresh IRI in the class's
namespace, as KnowRob's new_iri/2 does.

Every head of the table becomes hook clauses of its own when this file
is compiled, so the evaluator finds a model predicate by its functor.
*/

:- multifile
    kb_eval:term_goal/2,
    kb_eval:term_eval/3.

kb_eval:term_goal(new_iri(_), []).
kb_eval:term_goal(new_iri(_, _), []).

kb_eval:term_eval(new_iri(X), _, R) :-
    eval_new_iri(X, tracebot:'Entity', R).
kb_eval:term_eval(new_iri(X, Class), _, R) :-
    eval_new_iri(X, Class, R).

eval_new_iri(X, Class0, r(true, I, [])) :-
    expand_term_iris(Class0, Class),
    new_iri_for(Class, X),
    universal(I).

%  model_source(Head, Body): Head's meaning, with prefixed names; each
%  also becomes Head's hook clauses (evaluated as its body).

term_expansion(model_source(Head, Body),
               [ model_source(Head, Body),
                 kb_eval:term_goal(G, []),
                 (kb_eval:term_eval(G, C, R) :- eval_model(G, C, R))
               ]) :-
    functor(Head, Name, Arity),
    functor(G, Name, Arity).

:- discontiguous model_source/2.

eval_model(G, C, R) :-
    model_definition(G, Body),
    eval(Body, C, R).

%! model_definition(?Head, -Body) is nondet.
%
%  Body is the triple-level meaning of an activity-model Head.

model_definition(Head, Body) :-
    model_definition_(Head, Body).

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

%! new_iri_for(+Class, -IRI) is det.
%
%  A fresh IRI in Class's namespace, named after Class, as KnowRob's
%  new_iri/2 does.

new_iri_for(Class, X) :-
    (   nonvar(X)
    ->  must_be(atom, X)
    ;   iri_namespace(Class, NS, Local),
        repeat,
        random_suffix(Suffix),
        atomic_list_concat([NS, Local, '_', Suffix], X),
        \+ stored(pos, X, _, _, _, _, _, now),
        !
    ).

iri_namespace(Class, NS, Local) :-
    (   sub_atom(Class, B, 1, A, '#')
    ->  B1 is B + 1,
        sub_atom(Class, 0, B1, _, NS),
        sub_atom(Class, _, A, 0, Local)
    ;   NS = '', Local = Class
    ).

random_suffix(Suffix) :-
    length(Codes, 10),
    maplist(random_char, Codes),
    atom_codes(Suffix, Codes).

random_char(C) :-
    random_between(0, 61, N),
    nth0(N, `ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789`, C).

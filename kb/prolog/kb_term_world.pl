/*  TraceKB: the world state of a run, and postcondition conflicts.
*/
:- module(kb_term_world,
          [ world_state/4             % +Action, ?State, +Ctx, -Support
          ]).
:- use_module(library(lists)).
:- use_module(library(error)).
:- use_module(kb_model, [iri/2]).
:- use_module(kb_expand).
:- use_module(kb_ctx, [universal/1]).
:- use_module(kb_eval, [eval/3]).
:- use_module(kb_term_verification, [conflicting_rules/6]).

goal_expansion(G0, G) :- kb_goal_expansion(G0, G).

/** <module> World states of runs; postcondition conflicts

Each run (an episode) has its own world state: the episode's
`tracebot:hasWorldState` value, a `tracebot:WorldState` whose fluents
(`has_fluent/2`) the process rules read.  world_state(A, S) is the
state of the run action A belongs to: A's own `hasWorldState`, else the
nearest one up A's `dul:hasConstituent` parents (has_subevent/2, plan
steps through their sub-properties), else `tracebot:CurrentState`, the
one state of the report's example, for an action of no run.  The
default is a closed-world choice (like a SWRL built-in): it reads what
is told now.  The SWRL rule files reach it through the built-in
`worldState(?s, ?a)` (kb_builtins.pl), its result first as in swrlb.

postcondition_conflict(A, For, Against): the rule labelled For concludes
`is_successful(A, true)` and the rule labelled Against concludes
`is_successful(A, false)`, both with true bodies (a verifier's verdict
against a postcondition fluent, say).  is_successful(A) is then unknown,
its explanation naming both; this predicate is what an auditor asks to
find them.  Two-valued: false when there is no such pair.
*/

:- multifile
    kb_eval:term_goal/2,
    kb_eval:term_eval/3.

kb_eval:term_goal(world_state(_, _), []).
kb_eval:term_goal(postcondition_conflict(_, _, _), []).

kb_eval:term_eval(world_state(A, S), C, r(true, I, Support)) :-
    universal(I),
    world_state(A, S, C, Support).
kb_eval:term_eval(postcondition_conflict(A, For, Against), C, R) :-
    eval_conflict(A, For, Against, C, R).

%  A derivation chain deeper than this is not a run's action tree.
max_depth(32).

%! world_state(+Action, ?State, +Ctx, -Support) is det.
%
%  State is the world state of Action's run (see the module header);
%  Support the facts that link them (none for the default).

world_state(A, S, C, Support) :-
    must_be(atom, A),
    (   run_state(A, C, 0, S0, Support0)
    ->  Support = Support0
    ;   iri(tracebot:'CurrentState', S0),
        Support = []
    ),
    S = S0.

run_state(A, C, _, S, Support) :-
    iri(tracebot:hasWorldState, P),
    eval(holds(A, P, S), C, r(true, _, Support)),
    atom(S),
    !.
run_state(A, C, D, S, Support) :-
    max_depth(Max),
    D < Max,
    iri(dul:hasConstituent, P),
    eval(holds(Parent, P, A), C, r(true, _, Support1)),
    atom(Parent),
    Parent \== A,
    D1 is D + 1,
    run_state(Parent, C, D1, S, Support2),
    !,
    append(Support1, Support2, Support).

eval_conflict(A, For, Against, C, R) :-
    iri(tracebot:is_successful, P),
    findall(A-F-G-S, conflicting_rules(A, P, C, F, G, S), Found),
    universal(I),
    (   Found == []
    ->  R = r(false, I, [])
    ;   member(A-F0-G0-Support, Found),
        atom_string(F0, For), atom_string(G0, Against),
        R = r(true, I, Support)
    ).

/*  TraceKB: the three-valued kb_call evaluator, its core.
*/
:- module(kb_eval,
          [ eval/3,                   % +Goal, +Ctx, -Result
            exists_truth/4,           % +Goal, +Ctx, -Truth, -Support
            builtin_result/3          % :Goal, +Ctx, -Result
          ]).
:- use_module(library(lists)).
:- use_module(library(apply)).
:- use_module(library(error)).
:- use_module(library(solution_sequences)).
:- use_module(library(pairs)).
:- use_module(kb_ctx, [fresh/2, found/1, tolerant/3, ctx_tolerant/1, ctx_open/2, universal/1]).
:- use_module(kb_whitelist).

/** <module> Three-valued evaluation of kb_call queries: the core

eval(+Goal, +Ctx, -Result) enumerates results `r(Truth, Since-Until,
Support)` on backtracking, binding Goal's variables for each.  Truth is
`true`, `false` or `unknown` (QUERY_LANGUAGE.md section 5):

  - an atom yields its true instances, its refuted instances and, unless
    it is ground and decided, one residual result standing for every
    other candidate: `false` when a local closure excludes them,
    `unknown` otherwise;
  - a conjunction combines its parts with Kleene's strong logic;
  - the answer to a query is `true` when some result is true, `false`
    when every result is false and `unknown` otherwise.

Since-Until is the valid-time interval over which a true result holds.
Support lists what decided the result, for `explain`: facts, negative
facts, closures, missing atoms and built-in calls.  The context Ctx is
kb_ctx.pl's.

This module is the logic only: the control constructs (conjunction,
disjunction, if-then-else, the negations, once/ignore/limit/findall/
forall, call/N) and the closed-world Prolog built-ins.  The language
terms (triple/3, holds/3, the scope operators, occurs/1, the activity and
terminology predicates, ...) are evaluated by term files that plug into
the two multifile hooks below; this module loads none of them (kb_api.pl
does), so a term is added or changed without touching the core.  The
terms and their files:

  | kb_scope.pl             | `G during I`, `G since T`, `G until T`          |
  | kb_term_triple.pl       | triple/3, holds/3, has_type/2, rdf_list/2      |
  | kb_term_temporal.pl     | occurs/1, event_interval/3, Allen relations    |
  | kb_term_activity.pl     | the DUL/SOMA activity model, new_iri/1,2       |
  | kb_term_terminology.pl  | subclass_of/2, is_class/1, disjoint_with/2, ...|
  | kb_term_verification.pl | is_feasible/1, is_successful/1, is_functional/1|
  | kb_term_plan.pl         | plan_conforms/2, the plan deviations, ...      |
  | kb_builtins.pl          | builtin(Name, Args), the SWRL built-ins        |

Only what check_goal/1 (kb_whitelist.pl) allows is evaluated; everything
is checked before anything runs, and call/N re-checks at run time.
*/

%! term_goal(?Goal, -SubGoals) is semidet.
%
%  Hook: Goal is a language term a term file evaluates through
%  term_eval/3; SubGoals are the goals inside it that it evaluates in
%  turn (the goal of a scope operator), which the whitelist checks.  One
%  clause per term, its first argument the term's skeleton, so that both
%  the whitelist and eval/3 find a term by first-argument indexing on its
%  functor.

%! term_eval(+Goal, +Ctx, -Result) is nondet.
%
%  Hook: the results of the language term Goal in Ctx, as eval/3.  One
%  clause per term, each calling a predicate of its term file, so that no
%  clause depends on the order in which the term files are loaded.

:- multifile
    term_goal/2,
    term_eval/3.

%! eval(+Goal, +Ctx, -Result) is nondet.

eval(G, _, _) :-
    var(G),
    !,
    instantiation_error(G).
eval((A, B), C, R) :-
    !,
    eval(A, C, RA),
    eval_and(RA, A, B, C, R).
eval([], _, r(true, I, [])) :-
    !,
    universal(I).
eval([G], C, R) :-
    !,
    eval(G, C, R).
eval([G|Gs], C, R) :-
    !,
    eval((G, Gs), C, R).
eval((Cond -> Then ; Else), C, R) :-
    !,
    eval_if(Cond, Then, Else, C, R).
eval((Cond -> Then), C, R) :-
    !,
    eval_if(Cond, Then, fail, C, R).
eval((A ; B), C, R) :-
    !,
    (   eval(A, C, R)
    ;   eval(B, C, R)
    ).
eval(\+ G, C, R) :-
    !,
    eval_not(G, C, R).
eval(not(G), C, R) :-
    !,
    eval_not(G, C, R).
eval(naf(G), C, R) :-
    open_goal(G, C),
    !,
    closing_open(G, C, true, R).
eval(naf(G), C, r(T, I, [naf(G, T0)|S])) :-
    !,
    exists_truth(G, C, T0, S),
    universal(I),
    (   T0 == true
    ->  T = false
    ;   T = true
    ).
eval(once(G), C, R) :-
    !,
    eval_once(G, C, R).
eval(ignore(G), C, R) :-
    open_goal(G, C),
    !,
    closing_open(G, C, true, R).
eval(ignore(G), C, R) :-
    !,
    (   eval_once(G, C, R0),
        R0 = r(true, _, _)
    ->  R = R0
    ;   universal(I),
        R = r(true, I, [])
    ).
eval(limit(N, G), C, R) :-
    !,
    must_be(nonneg, N),
    fresh(C, C1),
    limit(N, (eval(G, C1, R), R = r(true, _, _))).
eval(findall(_, G, L), C, R) :-
    open_goal(G, C),
    !,
    closing_open(G, C, L = [], R).
eval(findall(T, G, L), C, R) :-
    !,
    fresh(C, C1),
    findall(T, eval(G, C1, r(true, _, _)), L0),
    builtin_result(unify_with_occurs_check(L, L0), C, R).
eval(forall(Cond, Action), C, R) :-
    !,
    eval_not((Cond, \+ Action), C, R).
eval(call(G), C, R) :-
    !,
    check_goal(G),
    eval(G, C, R).
eval(G, C, R) :-
    compound(G),
    compound_name_arguments(G, call, [G0|Extra]),
    !,
    must_be(callable, G0),
    G0 =.. L0,
    append(L0, Extra, L1),
    G1 =.. L1,
    check_goal(G1),
    eval(G1, C, R).
eval(true, _, r(true, I, [])) :-
    !,
    universal(I).
eval(fail, _, r(false, I, [])) :-
    !,
    universal(I).
eval(false, _, r(false, I, [])) :-
    !,
    universal(I).
eval(G, C, R) :-
    term_goal(G, _),
    !,
    term_eval(G, C, R).
eval(G, C, R) :-
    safe_builtin(G),
    !,
    builtin_result(G, C, R).
eval(G, _, _) :-
    unknown_goal(G).

%  Kleene conjunction.  A false first part decides; after an unknown one
%  the rest only matters if it is false, so it is asked once, as a closed
%  formula, and only while no true solution is known.  The variables the
%  unknown part A left unbound are open there: each stands for the values
%  A's result is about, which are not known, so the rest is false only if
%  it is false whatever they are (see open_goal/2).

eval_and(r(false, I, S), _, _, _, r(false, I, S)) :- !.
eval_and(r(true, IA, SA), _, B, C, R) :-
    !,
    eval(B, C, RB),
    and_true(RB, IA, SA, R).
eval_and(r(unknown, _, SA), A, B, C, r(T, I, S)) :-
    \+ found(C),
    tolerant(C, A, C1),
    bounded_truth(B, C1, TB, SB),
    universal(I),
    (   TB == false
    ->  T = false, S = SB
    ;   TB == unknown
    ->  T = unknown, append(SA, SB, S)
    ;   T = unknown, S = SA
    ).

and_true(r(false, I, S), _, _, r(false, I, S)) :- !.
and_true(r(unknown, _, SB), _, _, r(unknown, I, SB)) :-
    !,
    universal(I).
and_true(r(true, IB, SB), IA, SA, R) :-
    append(SA, SB, S),
    (   intersect(IA, IB, I)
    ->  R = r(true, I, S)
    ;   universal(I),
        R = r(unknown, I, [disjoint_intervals(IA, IB)|S])
    ).

intersect(S1-U1, S2-U2, S-U) :-
    S is max(S1, S2),
    U is min(U1, U2),
    S =< U.

%  After an unknown part, proving the rest false is worth a bounded
%  effort only: giving up leaves the conjunction unknown, which is always
%  sound (a large ontology would otherwise make every unknown answer
%  search it).

bounded_truth(B, C, T, S) :-
    call_with_inference_limit(refuted_truth(B, C, T0, S0), 200000, Outcome),
    (   Outcome == inference_limit_exceeded
    ->  T = unknown, S = [gave_up(B)]
    ;   T = T0, S = S0
    ).

%! exists_truth(+Goal, +Ctx, -Truth, -Support) is det.
%
%  The truth of Goal as an existentially closed formula: true if some
%  result is true, false if all are, unknown otherwise.  Goal's
%  variables stay unbound.

exists_truth(G, C, T, S) :-
    truth_until(true, G, C, T, S).

%  refuted_truth(+Goal, +Ctx, -Truth, -Support): as exists_truth/4, but
%  only whether Goal is false matters, so the search stops at the first
%  result that is not.

refuted_truth(G, C, T, S) :-
    truth_until(not_false, G, C, T, S).

%  truth_until(+Stop, +Goal, +Ctx, -Truth, -Support): Goal's results
%  noted until one is `true` (Stop `true`) or not `false` (`not_false`).

truth_until(Stop, G, C0, T, S) :-
    fresh(C0, C),
    State = state(false, []),
    (   \+ \+ ( eval(G, C, R),
                note_result(R, State),
                stops(Stop, R) )
    ->  true
    ;   true
    ),
    arg(1, State, T),
    arg(2, State, S).

stops(true, r(true, _, _)).
stops(not_false, r(T, _, _)) :-
    T \== false.

note_result(r(true, _, S), State) :-
    !,
    nb_setarg(1, State, true),
    nb_setarg(2, State, S).
note_result(r(unknown, _, S), State) :-
    !,
    nb_setarg(1, State, unknown),
    arg(2, State, S0),
    append(S0, S, S1),
    nb_setarg(2, State, S1).
note_result(r(false, _, S), State) :-
    (   arg(1, State, false)
    ->  arg(2, State, S0),
        append(S0, S, S1),
        nb_setarg(2, State, S1)
    ;   true
    ).

eval_not(G, C, R) :-
    open_goal(G, C),
    !,
    closing_open(G, C, true, R).
eval_not(G, C, r(T, I, S)) :-
    exists_truth(G, C, T0, S),
    negate(T0, T),
    universal(I).

negate(true, false).
negate(false, true).
negate(unknown, unknown).

eval_once(G, C, R) :-
    open_goal(G, C),
    !,
    closing_open(G, C, fail, R).
eval_once(G, C0, R) :-
    fresh(C0, C),
    State = state(false, []),
    (   eval(G, C, R0),
        note_result(R0, State),
        R0 = r(true, _, _)
    ->  R = R0
    ;   arg(1, State, T),
        arg(2, State, S),
        universal(I),
        R = r(T, I, S)
    ).

eval_if(Cond, _, Else, C, R) :-
    open_goal(Cond, C),
    !,
    closing_open(Cond, C, Else, R).
eval_if(Cond, Then, Else, C0, R) :-
    fresh(C0, C),
    State = state(false, []),
    (   eval(Cond, C, RC),
        note_result(RC, State),
        RC = r(true, _, SC)
    ->  eval(Then, C0, RT),
        prepend_support(SC, RT, R)
    ;   arg(1, State, false)
    ->  eval(Else, C0, R)
    ;   arg(2, State, S),
        universal(I),
        R = r(unknown, I, S)
    ).

prepend_support(S0, r(T, I, S), r(T, I, S1)) :-
    append(S0, S, S1).

%  open_goal(+Goal, +Ctx): Goal contains an open variable of Ctx, one
%  that stands for values not known (kb_ctx:ctx_open/2).

open_goal(G, C) :-
    ctx_open(C, Open),
    Open \== [],
    term_variables(G, Vs),
    member(V, Vs),
    member(O, Open),
    O == V,
    !.

%  closing_open(+Goal, +Ctx, +IfFalse, -Result): a construct that closes
%  Goal (a negation, once/1, ignore/1, findall/3, the condition of an
%  if-then-else) when Goal has open variables.  Only Goal being false
%  for every value of them decides it, as IfFalse; a true instance is
%  about known values, not the unknown ones the open variables stand for,
%  so otherwise the construct is unknown, and binds nothing.

closing_open(G, C, IfFalse, R) :-
    refuted_truth(G, C, T, S),
    (   T == false
    ->  eval(IfFalse, C, R0),
        prepend_support(S, R0, R)
    ;   universal(I),
        (   T == unknown -> R = r(unknown, I, S) ; R = r(unknown, I, []) )
    ).

%! builtin_result(:Goal, +Ctx, -Result) is nondet.
%
%  Goal, a closed-world Prolog goal, as a result: true (binding Goal's
%  variables, on backtracking once per solution) or false, supported by
%  `builtin(Goal)`.  In a tolerant context an instantiation error is an
%  unknown result, `missing(Goal)`, and so is a failure with an open
%  variable; other errors propagate.  The goals of
%  a query run in this module, which imports the libraries the
%  whitelist's built-ins come from.

:- meta_predicate builtin_result(0, +, -).

builtin_result(M:G, C, R) :-
    universal(I),
    catch(( call_builtin(G, M)
          *-> R = r(true, I, [builtin(G)])
          ;   builtin_failed(G, C, I, R)
          ),
          error(E, Ctx),
          builtin_error(E, Ctx, G, C, I, R)).

%  A built-in that fails with an open variable (one standing for values
%  not known, kb_ctx:ctx_open/2) is not refuted: a value could make it
%  true (`X == v`, `X @> a`, `atom(X)`), as an instantiation error says.
%  Only a unification that fails fails for every value.

builtin_failed(G, C, I, r(unknown, I, [missing(G)])) :-
    \+ unification(G),
    open_goal(G, C),
    !.
builtin_failed(G, _, I, r(false, I, [builtin(G)])).

unification(_ = _).
unification(unify_with_occurs_check(_, _)).

builtin_error(instantiation_error, _, G, C, I, r(unknown, I, [missing(G)])) :-
    ctx_tolerant(C),
    !.
builtin_error(E, Ctx, _, _, _, _) :-
    throw(error(E, Ctx)).

call_builtin(X = Y, _) :- !, unify_with_occurs_check(X, Y).
call_builtin(G, M) :- call(M:G).

/*  TraceKB: the SWRL built-ins.
*/
:- module(kb_builtins,
          [ computing_builtin/1       % ?Name
          ]).
:- use_module(library(lists)).
:- use_module(library(apply)).
:- use_module(library(error)).
:- use_module(kb_syntax).
:- use_module(kb_terms, [literal_value/2, same_value/2, xsd/2]).
:- use_module(kb_eval, [builtin_result/3, eval/3]).

/** <module> SWRL built-ins

The term `builtin(Name, Args)` of SWRL rule bodies (and of queries): the
built-ins of QUERY_LANGUAGE.md section 6 (swrlb:equal, add,
stringConcat, ...) as closed-world Prolog goals, evaluated like the
whitelisted Prolog built-ins by kb_eval:builtin_result/3.  Numbers
compare by value, text by content.  An input that is unbound is an
instantiation error, so that after an unknown atom in a body a built-in
stays unknown instead of failing.

A term file of its own because the built-in library is the part of the
rule language that grows: adding one is a clause of swrl_builtin/3 and,
when its first argument is its result, of computing_builtin/1, which the
rule planner (kb_swrl.pl) reads to order a body.

One built-in is TraceKB's own, not swrlb's: `worldState(?s, ?a)`, the
world state of the run action ?a belongs to (kb_term_world.pl), which
reads the store and so is evaluated as a query term, not a Prolog goal.
*/

:- multifile
    kb_eval:term_goal/2,
    kb_eval:term_eval/3.

kb_eval:term_goal(builtin(_, _), []).

kb_eval:term_eval(builtin(Name, Args), C, R) :-
    eval_builtin(Name, Args, C, R).

eval_builtin(worldState, [S, A], C, R) :-
    !,
    (   var(A)
    ->  builtin_result(bound_inputs([A], true), C, R)
    ;   eval(world_state(A, S), C, R)
    ).
eval_builtin(Name, Args, C, R) :-
    (   swrl_builtin(Name, Args, Goal)
    ->  (   computing_builtin(Name), Args = [_|Inputs] -> true ; Inputs = Args ),
        builtin_result(bound_inputs(Inputs, Goal), C, R)
    ;   length(Args, N),
        existence_error(swrl_builtin, Name/N)
    ).

%! computing_builtin(?Name) is nondet.
%
%  The built-ins whose first argument is their result.

computing_builtin(add).        computing_builtin(subtract).
computing_builtin(multiply).   computing_builtin(divide).
computing_builtin(mod).        computing_builtin(pow).
computing_builtin(abs).        computing_builtin(booleanNot).
computing_builtin(stringConcat). computing_builtin(stringLength).
computing_builtin(upperCase).  computing_builtin(lowerCase).
computing_builtin(worldState).

%  SWRL built-ins (swrlb:) as closed-world Prolog goals.

swrl_builtin(equal, [A, B], same_literal(A, B)).
swrl_builtin(notEqual, [A, B], \+ same_literal(A, B)).
swrl_builtin(lessThan, [A, B], numeric_compare(<, A, B)).
swrl_builtin(lessThanOrEqual, [A, B], numeric_compare(=<, A, B)).
swrl_builtin(greaterThan, [A, B], numeric_compare(>, A, B)).
swrl_builtin(greaterThanOrEqual, [A, B], numeric_compare(>=, A, B)).
swrl_builtin(add, [R, A, B], arith(R, A + B)).
swrl_builtin(subtract, [R, A, B], arith(R, A - B)).
swrl_builtin(multiply, [R, A, B], arith(R, A * B)).
swrl_builtin(divide, [R, A, B], arith(R, A / B)).
swrl_builtin(mod, [R, A, B], arith(R, A mod B)).
swrl_builtin(pow, [R, A, B], arith(R, A ** B)).
swrl_builtin(abs, [R, A], arith(R, abs(A))).
swrl_builtin(booleanNot, [R, A], boolean_not(R, A)).
swrl_builtin(stringConcat, [R|Parts], text_concat(Parts, R)).
swrl_builtin(stringLength, [N, S], text_length(S, N)).
swrl_builtin(upperCase, [R, S], text_case(upper, S, R)).
swrl_builtin(lowerCase, [R, S], text_case(lower, S, R)).
swrl_builtin(contains, [S, T], text_contains(S, T)).
swrl_builtin(startsWith, [S, T], text_starts(S, T)).
swrl_builtin(endsWith, [S, T], text_ends(S, T)).

%  Helpers the built-ins call; numbers compare by value, text by content.
%  An unbound input is an instantiation error, so that after an unknown
%  atom a built-in stays unknown instead of failing.

bound_inputs(Inputs, Goal) :-
    (   ground(Inputs) -> call(Goal) ; instantiation_error(Inputs) ).

same_literal(A, B) :- same_value(A, B), !.
same_literal(A, B) :- text_of(A, T), text_of(B, T).
numeric_compare(Op, A, B) :-
    literal_value(A, VA), literal_value(B, VB),
    Goal =.. [Op, VA, VB], call(Goal).
arith(R, Expression0) :-
    Expression0 =.. [Op|Args0],
    maplist(literal_value, Args0, Args),
    Expression =.. [Op|Args],
    V is Expression,
    (   var(R) -> R = V ; literal_value(R, RV), RV =:= V ).
boolean_not(R, A) :-
    xsd(boolean, T),
    (   A == true^^T -> R = false^^T ; A == false^^T -> R = true^^T ).
text_of(X, T) :- string(X), !, T = X.
text_of(X^^_, T) :- atomic(X), !, atom_string(X, T).
text_of(X, T) :- atom(X), atom_string(X, T).
text_of(X, T) :- number(X), number_string(X, T).
text_concat(Parts, R) :- maplist(text_of, Parts, Ts), atomics_to_string(Ts, R).
text_length(S, N) :- text_of(S, T), string_length(T, N).
text_case(upper, S, R) :- text_of(S, T), string_upper(T, R).
text_case(lower, S, R) :- text_of(S, T), string_lower(T, R).
text_contains(S, T) :- text_of(S, A), text_of(T, B), sub_string(A, _, _, _, B), !.
text_starts(S, T) :- text_of(S, A), text_of(T, B), string_concat(B, _, A), !.
text_ends(S, T) :- text_of(S, A), text_of(T, B), string_concat(_, B, A), !.

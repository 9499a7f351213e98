/*  TraceKB: the whitelist of what kb_call may evaluate.
*/
:- module(kb_whitelist,
          [ check_goal/1,             % +Goal
            safe_builtin/1,           % @Goal
            unknown_goal/1            % +Goal
          ]).
:- use_module(library(error), [existence_error/2, type_error/2]).

/** <module> The whitelist: what a query may call

A query is checked whole by check_goal/1 before anything runs (kb_api.pl,
kb_project.pl), and call/N re-checks its goal at run time (kb_eval.pl).
A goal is allowed when it is

  - a control construct of the evaluator (control/2 below), whose
    sub-goals are checked in turn;
  - a language term some term file plugs into the evaluator
    (kb_eval:term_goal/2), with the sub-goals it evaluates (a scope
    operator's goal);
  - a closed-world Prolog built-in of safe_builtin/1.

Everything else is an existence error naming the predicate, so the
refusal reads the same whether the predicate exists in SWI-Prolog or not.
It is a module of its own so that the list of what a query may do is in
one short file, for review.
*/

%! check_goal(+Goal) is det.
%
%  Raises an error for the first sub-goal of Goal that kb_call does not
%  evaluate.  Variables are allowed: call/1 checks them when bound.

check_goal(G) :-
    var(G),
    !.
check_goal(G) :-
    control(G, Subgoals),
    !,
    check_goals(Subgoals).
check_goal(G) :-
    kb_eval:term_goal(G, Subgoals),
    !,
    check_goals(Subgoals).
check_goal(G) :-
    safe_builtin(G),
    !.
check_goal(G) :-
    unknown_goal(G).

%  check_goals(+Goals): as maplist(check_goal, Goals), one call cheaper
%  for the empty list most terms have (every ask checks its atoms).

check_goals([]).
check_goals([G|Gs]) :-
    check_goal(G),
    check_goals(Gs).

%! unknown_goal(+Goal) is det.
%
%  Throws the error for a goal kb_call does not evaluate: an existence
%  error for a callable term, qualified when Goal is, else a type error.

unknown_goal(M:G) :-
    callable(G),
    !,
    functor(G, Name, Arity),
    existence_error(procedure, M:Name/Arity).
unknown_goal(G) :-
    (   callable(G)
    ->  functor(G, Name, Arity),
        existence_error(procedure, Name/Arity)
    ;   type_error(callable, G)
    ).

%  control(?Construct, -SubGoals): the evaluator's control constructs
%  (kb_eval:eval/3) and the sub-goals each evaluates.

control((A, B), [A, B]).
control((A ; B), [A, B]).
control((A -> B), [A, B]).
control(\+ A, [A]).
control(not(A), [A]).
control(naf(A), [A]).
control(once(A), [A]).
control(ignore(A), [A]).
control(limit(_, A), [A]).
control(findall(_, A, _), [A]).
control(forall(A, B), [A, B]).
control(call(A), [A]).
control(G, []) :-
    compound(G),
    compound_name_arguments(G, call, [_, _|_]).
control(true, []).
control(fail, []).
control(false, []).
control([], []).
control([G|Gs], [G|Gs]).

%! safe_builtin(@Goal) is semidet.
%
%  The closed-world built-ins a query may call: comparison, arithmetic,
%  type checks, list and text predicates.  None of them reads or writes
%  files, runs goals given as arguments or changes the database.

safe_builtin(G) :-
    callable(G),
    functor(G, Name, Arity),
    safe_builtin(Name, Arity).

safe_builtin(=, 2).        safe_builtin(\=, 2).
safe_builtin(==, 2).       safe_builtin(\==, 2).
safe_builtin(@<, 2).       safe_builtin(@>, 2).
safe_builtin(@=<, 2).      safe_builtin(@>=, 2).
safe_builtin(compare, 3).  safe_builtin(is, 2).
safe_builtin(=:=, 2).      safe_builtin(=\=, 2).
safe_builtin(<, 2).        safe_builtin(>, 2).
safe_builtin(=<, 2).       safe_builtin(>=, 2).
safe_builtin(succ, 2).     safe_builtin(plus, 3).
safe_builtin(between, 3).
safe_builtin(var, 1).      safe_builtin(nonvar, 1).
safe_builtin(atom, 1).     safe_builtin(number, 1).
safe_builtin(integer, 1).  safe_builtin(float, 1).
safe_builtin(atomic, 1).   safe_builtin(compound, 1).
safe_builtin(callable, 1). safe_builtin(is_list, 1).
safe_builtin(string, 1).   safe_builtin(ground, 1).
safe_builtin(is_dict, 1).
safe_builtin(functor, 3).  safe_builtin(arg, 3).
safe_builtin(=.., 2).      safe_builtin(copy_term, 2).
safe_builtin(length, 2).   safe_builtin(member, 2).
safe_builtin(memberchk, 2). safe_builtin(append, 3).
safe_builtin(append, 2).   safe_builtin(nth0, 3).
safe_builtin(nth1, 3).     safe_builtin(last, 2).
safe_builtin(reverse, 2).  safe_builtin(msort, 2).
safe_builtin(sort, 2).     safe_builtin(sort, 4).
safe_builtin(keysort, 2).  safe_builtin(list_to_set, 2).
safe_builtin(sum_list, 2). safe_builtin(sumlist, 2).
safe_builtin(max_list, 2). safe_builtin(min_list, 2).
safe_builtin(max_member, 2). safe_builtin(min_member, 2).
safe_builtin(numlist, 3).  safe_builtin(subtract, 3).
safe_builtin(intersection, 3). safe_builtin(union, 3).
safe_builtin(delete, 3).
safe_builtin(select, 3).   safe_builtin(selectchk, 3).
safe_builtin(permutation, 2). safe_builtin(flatten, 2).
safe_builtin(pairs_keys_values, 3). safe_builtin(pairs_keys, 2).
safe_builtin(pairs_values, 2).
safe_builtin(atom_concat, 3). safe_builtin(atom_length, 2).
safe_builtin(atom_chars, 2).  safe_builtin(atom_codes, 2).
safe_builtin(atom_number, 2). safe_builtin(atom_string, 2).
safe_builtin(number_codes, 2). safe_builtin(number_string, 2).
safe_builtin(char_code, 2).   safe_builtin(sub_atom, 5).
safe_builtin(upcase_atom, 2). safe_builtin(downcase_atom, 2).
safe_builtin(atomic_list_concat, 2). safe_builtin(atomic_list_concat, 3).
safe_builtin(string_concat, 3). safe_builtin(string_length, 2).
safe_builtin(string_chars, 2).  safe_builtin(string_codes, 2).
safe_builtin(string_to_atom, 2). safe_builtin(sub_string, 5).
safe_builtin(split_string, 4).  safe_builtin(string_lower, 2).
safe_builtin(string_upper, 2).  safe_builtin(string_code, 3).

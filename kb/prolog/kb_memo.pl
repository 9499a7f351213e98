/*  TraceKB: what the evaluator remembers, and how deep it derives.
*/
:- module(kb_memo,
          [ memoised/1,               % :Goal
            memo/5,                   % +Item, +Ctx, ?Template, :Goal, -Result
            remembered/5,             % +Atom, +Ctx, ?Template, :Goal, -Result
            nested/2,                 % +Atom, :Goal
            tabled/3,                 % +Atom, ?Template, :Goal
            deriving/0,
            cached/5                  % +Key, +Kind, +View, -Value, :Goal
          ]).
:- use_module(library(lists), [member/2, append/3]).
:- use_module(kb_ctx, [ctx_key/3]).
:- use_module(kb_store, [terminology_generation/1]).

/** <module> Remembering results and bounding derivations

Three stores of computed results, each with its own lifetime, kept in one
module so their invalidation is in one place:

  - cached/5: facts about the terminology (a property's OWL profile, the
    classes rules conclude, a rule's body plan), for the view `now`, until
    the terminology changes (kb_store:terminology_generation/1);
  - memo/5 and remembered/5: the results of the ground atoms rule bodies
    and class definitions evaluate, for the length of one ask
    (memoised/1);
  - nested/2: the derivations open on the current branch, so recursive
    rules and cyclic definitions terminate;
  - tabled/3: the true results found so far of the derivations of atoms
    with an unbound argument open on the current branch, so that a
    recursive rule re-entering one finds all its results (a fixpoint).

A memo is kept only if no derivation was cut short while it was computed
(a cut-short result depends on the derivations open at the time), which
is why the three share a module.
*/

:- meta_predicate
    memoised(0),
    memo(+, +, ?, 0, -),
    remembered(+, +, ?, 0, -),
    nested(+, 0),
    tabled(+, ?, 0),
    cached(+, +, +, -, 0).

%! cached(+Key, +Kind, +View, -Value, :Goal) is det.
%
%  Value as Goal computes it, Kind of what Key (a resource) is; for the
%  view `now` computed once per terminology generation.

:- dynamic owl_cache/4.               % Key, Kind, Generation, Value

cached(Key, Kind, now, Value, Goal) :-
    !,
    terminology_generation(G),
    (   owl_cache(Key, Kind, G, Value0)
    ->  Value = Value0
    ;   once(Goal),
        (   once(owl_cache(_, _, G0, _)), G0 \== G
        ->  retractall(owl_cache(_, _, _, _))
        ;   true
        ),
        assertz(owl_cache(Key, Kind, G, Value))
    ).
cached(_, _, _, _, Goal) :-
    once(Goal).

%! nested(+Atom, :Goal) is nondet.
%
%  Runs Goal to derive Atom unless a variant of Atom is being derived
%  already (a cycle) or eight derivations are open.  A refusal is
%  counted: what was derived meanwhile is partial, and memo/5 does not
%  keep it.

nested(Atom, Goal) :-
    (   nb_current(kb_deriving, Open0), is_list(Open0) -> true ; Open0 = [] ),
    (   length(Open0, Depth),
        Depth < 8,
        \+ ( member(Active, Open0), Active =@= Atom )
    ->  b_setval(kb_deriving, [Atom|Open0]),
        call(Goal)
    ;   flag(kb_cut_derivations, N, N + 1),
        fail
    ).

%! tabled(+Atom, ?Template, :Goal) is nondet.
%
%  The results of Goal, as Template, deriving the atom Atom, which is not
%  ground.  Inside the derivation a variant of Atom re-entered (a
%  recursive rule: `reaches(X, a)` needs `reaches(Y, a)`) yields the true
%  results found so far instead of nothing.  Goal's results come as it
%  finds them; once it has none left, if it was re-entered, it is run
%  again with the results found so far until it finds no new true one,
%  and only the new ones come.  That is the least fixpoint, which stopping
%  at the cycle (nested/2) misses when Atom has an unbound argument.  The
%  answers are finite on finite facts; the passes are bounded all the
%  same (a rule that makes new individuals), and a cut-short table is
%  counted like a cut-short derivation.

tabled(Atom, Template, Goal) :-
    (   nb_current(kb_tables, Tables0), is_list(Tables0) -> true ; Tables0 = [] ),
    (   member(Table, Tables0),
        arg(1, Table, Active),
        Active =@= Atom
    ->  flag(kb_cut_derivations, N, N + 1),
        nb_setarg(3, Table, true),
        arg(2, Table, Answers),
        member(Atom-Template, Answers)
    ;   copy_term(Atom, Key),
        Table = table(Key, [], false),
        b_setval(kb_tables, [Table|Tables0]),
        (   call(Goal),
            note_answer(Table, Atom, Template)
        ;   completion(Table, Atom, Template, Goal, 1)
        ),
        b_setval(kb_tables, Tables0)
    ).

note_answer(Table, Atom, Template) :-
    (   true_result(Template),
        arg(2, Table, Answers),
        \+ ( member(A-_, Answers), A =@= Atom )
    ->  nb_setarg(2, Table, [Atom-Template|Answers])
    ;   true
    ).

true_result(_-r(true, _, _)).

%  completion(+Table, ?Atom, ?Template, :Goal, +Pass): after Goal's
%  results, while a pass re-entered the table and found true results it
%  did not have, yield those and run another.

completion(Table, Atom, Template, Goal, Pass) :-
    arg(3, Table, true),
    (   Pass =< 16
    ->  nb_setarg(3, Table, false),
        arg(2, Table, Known),
        findall(Atom-Template, ( call(Goal), true_result(Template) ), Results),
        new_answers(Results, Known, New),
        New \== [],
        append(New, Known, Answers),
        nb_setarg(2, Table, Answers),
        (   member(Atom-Template, New)
        ;   Pass1 is Pass + 1,
            completion(Table, Atom, Template, Goal, Pass1)
        )
    ;   flag(kb_cut_derivations, N, N + 1),
        fail
    ).

new_answers([], _, []).
new_answers([A-T|Rs], Known, New) :-
    (   member(K-_, Known), K =@= A
    ->  new_answers(Rs, Known, New)
    ;   New = [A-T|New1],
        new_answers(Rs, [A-T|Known], New1)
    ).

%! deriving is semidet.
%
%  A derivation is open (nested/2).

deriving :-
    nb_current(kb_deriving, [_|_]).

%! memoised(:Goal) is nondet.
%
%  Runs Goal (an ask) remembering, until it ends, the results of the
%  ground atoms that rule bodies and class definitions evaluate: the same
%  atom recurs in many bodies, and a remembered result saves deriving it
%  again.  A result is remembered only if no derivation was cut short
%  (a cycle or the depth limit) while it was computed, since such a
%  result depends on the derivations open at the time.

memoised(Goal) :-
    setup_call_cleanup(nb_setval(kb_memo, on), Goal, end_memo).

:- dynamic memo_/3.                   % Hash, Key, Results

%  kb_memo is `off` outside an ask, `on` in one, and `used` once the ask
%  remembered a result: most asks remember none and need no retractall.

end_memo :-
    (   nb_current(kb_memo, used)
    ->  retractall(memo_(_, _, _))
    ;   true
    ),
    nb_setval(kb_memo, off).

%! remembered(+Atom, +Ctx, ?Template, :Goal, -Result) is nondet.
%
%  The results of Goal, as Template, for Atom in Ctx.  Atoms asked at the
%  top of a query are evaluated once each and not remembered.

remembered(Atom, C, Template, Goal, R) :-
    deriving,
    !,
    memo(Atom, C, Template, Goal, R).
remembered(_, _, R, Goal, R) :-
    call(Goal).

%! memo(+Item, +Ctx, ?Template, :Goal, -Result) is nondet.
%
%  Goal's results for Item in Ctx, as Template, computed once per ask.
%  Template is unbound when Goal runs, so all its results are remembered
%  whatever Result the caller wants.

memo(Item, C, Template, Goal, R) :-
    nb_current(kb_memo, State),
    State \== off,
    !,
    ctx_key(C, Item, Key),
    term_hash(Key, Hash),
    (   memo_(Hash, Key, Results)
    ->  true
    ;   get_flag(kb_cut_derivations, Cuts),
        findall(Template, Goal, Results),
        (   get_flag(kb_cut_derivations, Cuts)
        ->  nb_setval(kb_memo, used),
            assertz(memo_(Hash, Key, Results))
        ;   true
        )
    ),
    member(R, Results).
memo(_, _, R, Goal, R) :-
    call(Goal).

/*  TraceKB: the evaluation context of a query.
*/
:- module(kb_ctx,
          [ new_ctx/5,                % +View, +Now, +Scope, +Explain, -Ctx
            ctx_view/2,               % +Ctx, -View
            ctx_now/2,                % +Ctx, -Now
            ctx_scope/2,              % +Ctx, -Scope
            ctx_explaining/1,         % +Ctx
            ctx_explaining_decisive/1, % +Ctx
            ctx_tolerant/1,           % +Ctx
            ctx_open/2,               % +Ctx, -Open
            ctx_key/3,                % +Ctx, +Item, -Key
            with_scope/3,             % +Ctx0, +Scope, -Ctx
            tolerant/3,               % +Ctx0, +Vars, -Ctx
            fresh/2,                  % +Ctx0, -Ctx
            wanting_true/2,           % +Ctx0, -Ctx
            found/1,                  % +Ctx
            set_found/1,              % +Ctx
            universal/1               % -Interval
          ]).

/** <module> The evaluation context

Every evaluator module passes the same context term along, and only this
module knows its shape, so that a field can be added without touching the
evaluator, the term files or the entry point (kb_api.pl).  It is its own
module because all of them need it and it needs none of them.

The context is `ctx(View, Now, Scope, Mode, Found, Explain)`:

  - View selects beliefs: `now` or `at(T)`, a transaction time
    (kb_store.pl);
  - Now is the valid-time present, Unix seconds;
  - Scope is `cover(A, B)` (a fact must hold over all of [A,B]) or `any`
    (kb_scope.pl);
  - Mode is `strict` or `tolerant(Open)`: inside the unknown branch of
    a conjunction an instantiation error of a built-in is an unknown, not
    an error, and Open lists the *open* variables, those the unknown
    part left unbound: each stands for a value that is not known, so
    that what is decided about the rest must hold for every value
    (kb_eval.pl);
  - Found is a cell set once a true solution exists, so that branches
    that could only add unknown results can be pruned;
  - Explain is `false` to save collecting what rule bodies miss, `true`
    when the caller reads the support of results focused on the decisive
    atoms (kb_focus.pl), `all` when it reads every atom the bodies miss.

Results are `r(Truth, Since-Until, Support)`; universal/1 is the interval
of a result that holds at every time.
*/

%! new_ctx(+View, +Now, +Scope, +Explain, -Ctx) is det.
%
%  A strict context in which no true solution is known yet.

new_ctx(View, Now, Scope, Explain, ctx(View, Now, Scope, strict, found(false), Explain)).

%! ctx_view(+Ctx, -View) is det.
%! ctx_now(+Ctx, -Now) is det.
%! ctx_scope(+Ctx, -Scope) is det.

ctx_view(ctx(View, _, _, _, _, _), View).
ctx_now(ctx(_, Now, _, _, _, _), Now).
ctx_scope(ctx(_, _, Scope, _, _, _), Scope).

%! ctx_explaining(+Ctx) is semidet.
%
%  The caller reads the support of undecided results.

ctx_explaining(ctx(_, _, _, _, _, Explain)) :-
    Explain \== false.

%! ctx_explaining_decisive(+Ctx) is semidet.
%
%  The caller reads only the decisive atoms that undecided rule bodies
%  miss (`explain: true`), not every one (`explain: "all"`).

ctx_explaining_decisive(ctx(_, _, _, _, _, true)).

%! ctx_tolerant(+Ctx) is semidet.
%
%  An instantiation error of a built-in is an unknown here.

ctx_tolerant(ctx(_, _, _, tolerant(_), _, _)).

%! ctx_open(+Ctx, -Open) is det.
%
%  Open lists the variables that stand for values not known: those an
%  unknown part of an enclosing conjunction left unbound (`[]` in a
%  strict context).  Some may have been bound since.

ctx_open(ctx(_, _, _, tolerant(Open), _, _), Open) :- !.
ctx_open(_, []).

%! ctx_key(+Ctx, +Item, -Key) is det.
%
%  Key identifies Item's results in Ctx: Item with every part of Ctx a
%  result can depend on (View, Scope, Mode and whether a true solution is
%  known), for remembering them (kb_memo.pl).  The open variables are
%  left out: they can only matter to an Item that contains them, and
%  then the Item is not ground and not remembered.

ctx_key(ctx(View, _, Scope, Mode, found(Found), _), Item, k(Item, View, Scope, Kind, Found)) :-
    mode_kind(Mode, Kind).

mode_kind(strict, strict).
mode_kind(tolerant(_), tolerant).

%! with_scope(+Ctx0, +Scope, -Ctx) is det.
%! tolerant(+Ctx0, +Vars, -Ctx) is det.
%! fresh(+Ctx0, -Ctx) is det.
%! wanting_true(+Ctx0, -Ctx) is det.
%
%  Ctx0 with another valid-time scope; in tolerant mode, with the
%  variables of Vars that are unbound open as well; with a new cell
%  in which no true solution is known (for a sub-query whose results are
%  collected on their own); with a cell that says one is known already
%  (only true results are wanted).

with_scope(ctx(V, N, _, M, F, E), Scope, ctx(V, N, Scope, M, F, E)).
tolerant(ctx(V, N, S, M, F, E), Vars, ctx(V, N, S, tolerant(Open), F, E)) :-
    (   M = tolerant(Open0) -> true ; Open0 = [] ),
    term_variables(Vars-Open0, Open).
fresh(ctx(V, N, S, M, _, E), ctx(V, N, S, M, found(false), E)).
wanting_true(ctx(V, N, S, M, _, E), ctx(V, N, S, M, found(true), E)).

%! found(+Ctx) is semidet.
%
%  A true solution is known in Ctx.

found(ctx(_, _, _, _, found(true), _)).

%! set_found(+Ctx) is det.
%
%  Notes that a true solution is known in Ctx, destructively: every
%  context sharing the cell sees it, also after backtracking.

set_found(ctx(_, _, _, _, Cell, _)) :-
    nb_setarg(1, Cell, true).

%! universal(-Interval) is det.
%
%  The valid-time interval [0, inf].

universal(0.0-1.0Inf).

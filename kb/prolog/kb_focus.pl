/*  TraceKB: the decisive atoms of an undecided rule-derived atom.
*/
:- module(kb_focus,
          [ decisive_gaps/2           % +Results, -Items
          ]).
:- use_module(library(lists)).
:- use_module(library(apply)).
:- use_module(library(pairs)).
:- use_module(kb_model, [iri/2]).

/** <module> Focused explanations: the decisive atoms

An undecided atom derived by rules (a completed head such as
`is_successful(A)`, or a derivable triple) is explained by what its rule
bodies miss.  Every rule whose body is not false gives one or more
undecided *branches* (one per binding of the body's variables), each with
its *missing set*: the body atoms that are unknown in it.  Listing them
all names every atom of every rule the head has; the explanation an
auditor reads by default (`explain: true`) holds only the decisive ones
(QUERY_LANGUAGE.md section 5), chosen from the rule structure alone:

  - A *guard* of a branch is a missing class atom `triple(X, rdf:type, C)`
    whose X is an argument of the asked atom (an individual, or the
    variable of an open question, `is_successful(A)`): the rule's
    condition on what the asked thing is.
  - A rule *applies* when one of its branches misses no guard.
  - When some rule applies, the others are left out (the asked thing is
    not known to be what they are about), and each rule that applies
    contributes the minimal missing sets of its branches without a guard:
    told true together, such a set makes the rule fire; told false, any
    one of its atoms refutes that branch.
  - When no rule applies, each rule contributes the minimal guard sets of
    its branches: the fact that, told false, refutes the rule, and told
    true, makes it apply.
  - A set is minimal when no other branch's set is *covered* by it: a set
    A is covered by B when each atom of A is an instance of an atom of B
    (B asks for the same facts, or more general ones, and maybe more).
    Equal sets count once.
  - A branch that misses no atom of its own is undecided through a
    nested defined head: it contributes `rule(Label)` and the nested
    head's decisive items; or through a verdict GMP mode does not take
    (kb_validation.pl): `rule(Label, unvalidated(V, Digest))`.

`explain: "all"` does not come here: it lists every missing atom.
*/

%! decisive_gaps(+Results:list, -Items:list) is det.
%
%  Items are the decisive `rule(Label, missing(Atom))` (and `rule(Label)`
%  with nested items) of Results, `Label-r(Truth, Interval, Support)-Asked`
%  terms of the asked atom's rule bodies, one per branch, Asked the asked
%  atom's subject and object as the branch bound them; only the unknown
%  ones count.

decisive_gaps(Results, Items) :-
    iri(rdf:type, Type),
    findall(L-B, ( member(L-r(unknown, _, S)-Asked, Results),
                   branch(S, Type, Asked, B) ),
            Branches),
    (   member(_-b([], _, _), Branches)
    ->  include(applying, Branches, Chosen),
        Kind = applying
    ;   Chosen = Branches,
        Kind = guarded
    ),
    pairs_keys(Chosen, Labels0),
    list_to_set(Labels0, Labels),
    maplist(label_items(Kind, Chosen), Labels, Nested),
    append(Nested, Items).

applying(_-b([], _, _)).

%  branch(+Support, +Type, +Asked, -Branch): Branch is
%  b(Guards, Others, Nested): the missing guards, the other missing atoms,
%  and, when the branch misses no atom of its own, the nested rule items.

branch(Support, Type, Asked, b(Guards, Others, Nested)) :-
    missing_atoms(Support, As0),            % not findall/3: a guard shares Asked's variables
    variant_set(As0, As),
    partition(guard(Type, Asked), As, Guards, Others),
    (   As == []
    ->  findall(I, ( member(I, Support), nested_item(I) ), Nested0),
        variant_set(Nested0, Nested)
    ;   Nested = []
    ).

%  What a branch without missing atoms of its own passes on: the nested
%  head's decisive atoms, or a verdict it may not take (GMP mode, an
%  unvalidated learned model: kb_validation.pl).

nested_item(rule(_, missing(_))).
nested_item(rule(_, unvalidated(_, _))).
nested_item(unvalidated(_, _)).

missing_atoms([], []).
missing_atoms([I|Is], As) :-
    (   I = missing(A)
    ->  As = [A|As1]
    ;   As = As1
    ),
    missing_atoms(Is, As1).

guard(Type, Asked, triple(X, P, C)) :-
    P == Type,
    atom(C),
    (   atom(X) ; var(X) ),
    member(Y, Asked),
    Y == X,
    !.

%  label_items(+Kind, +Branches, +Label, -Items): Label's items from its
%  branches whose missing atoms (applying) or guards (guarded) form a
%  minimal set.

label_items(Kind, Branches, Label, Items) :-
    findall(N-Set, ( member(Label-B, Branches),
                     findall(A, branch_atom(Kind, B, A), Set),
                     length(Set, N) ),
            Sized),
    keysort(Sized, Ascending),
    pairs_values(Ascending, Sets),
    foldl(keep_minimal, Sets, [], Minimal),
    reverse(Minimal, InOrder),
    append(InOrder, As0),
    variant_set(As0, As),
    findall(B, member(Label-B, Branches), Bs),
    (   As == []
    ->  findall(N, ( member(b(_, _, Ns), Bs), member(N, Ns) ), Nested0),
        variant_set(Nested0, Nested1),
        maplist(labelled(Label), Nested1, Nested),
        Items = [rule(Label)|Nested]
    ;   findall(rule(Label, missing(A)), member(A, As), Items)
    ).

labelled(Label, unvalidated(V, D), rule(Label, unvalidated(V, D))) :- !.
labelled(_, Item, Item).

%  keep_minimal(+Set, +Kept0, -Kept): Set is kept unless a kept set (no
%  larger, as the sets come smallest first) is covered by it.

keep_minimal(Set, Kept0, Kept) :-
    (   member(K, Kept0), covered(K, Set)
    ->  Kept = Kept0
    ;   Kept = [Set|Kept0]
    ).

covered(A, B) :-
    forall(member(X, A), ( member(Y, B), subsumes_term(Y, X) )).

branch_atom(applying, b(_, Others, _), A) :- member(A, Others).
branch_atom(guarded, b(Guards, _, _), A) :- member(A, Guards).

%  variant_set(+List, -Set): Set is List without the elements that are
%  variants (=@=) of an earlier one, in order: missing atoms of different
%  branches have variables of their own.

variant_set([], []).
variant_set([X|Xs], [X|Ys]) :-
    exclude(=@=(X), Xs, Rest),
    variant_set(Rest, Ys).

/*  TraceKB: terms, prefixes and the JSON value encoding.
*/
:- module(kb_terms,
          [ kb_prefix/2,              % ?Prefix, ?Namespace
            add_prefix/2,             % +Prefix, +Namespace
            added_prefixes/1,         % -List
            clear_prefixes/0,
            prefix_generation/1,      % -Generation
            expand_term_iris/2,       % +QueryTerm, -Expanded
            expand_resource/2,        % +Term, -IRI
            literal_value/2,          % +Literal, -Number
            numeric_literal/1,        % @Term
            same_value/2,             % +Value1, +Value2
            value_json/2,             % +Value, -JSON
            xsd/2                     % ?Local, ?IRI
          ]).
:- use_module(library(apply)).
:- use_module(library(lists)).
:- use_module(library(error)).
:- use_module(kb_syntax).

/** <module> Terms of the query language

Resources are atoms holding the full IRI.  `prefix:local` is expanded when
a query is read (QUERY_LANGUAGE.md section 1); an unknown prefix raises an
existence error rather than minting a new IRI.  Literals are stored in a
normal form so that values compare by value:

  - xsd:integer and xsd:double values are plain Prolog numbers;
  - strings are SWI-Prolog strings;
  - other typed literals are `Value^^TypeIRI`, where Value is a number for
    the XSD numeric types and the lexical atom otherwise;
  - `term(T)` holds an arbitrary Prolog term.
*/

:- dynamic prefix_/2.

builtin_prefix(rdf,      'http://www.w3.org/1999/02/22-rdf-syntax-ns#').
builtin_prefix(rdfs,     'http://www.w3.org/2000/01/rdf-schema#').
builtin_prefix(owl,      'http://www.w3.org/2002/07/owl#').
builtin_prefix(xsd,      'http://www.w3.org/2001/XMLSchema#').
builtin_prefix(dul,      'http://www.ontologydesignpatterns.org/ont/dul/DUL.owl#').
builtin_prefix(soma,     'http://www.ease-crc.org/ont/SOMA.owl#').
builtin_prefix(tracebot, 'http://www.semanticweb.org/smile/ontologies/2022/2/TraceBot#').

%! kb_prefix(?Prefix, ?Namespace) is nondet.
%
%  True when Prefix abbreviates Namespace: a built-in prefix or one added
%  by a loaded ontology.

kb_prefix(Prefix, NS) :-
    builtin_prefix(Prefix, NS).
kb_prefix(Prefix, NS) :-
    prefix_(Prefix, NS),
    \+ builtin_prefix(Prefix, _).

%! add_prefix(+Prefix, +Namespace) is det.
%
%  Registers Prefix.  Built-in prefixes cannot be redefined; a prefix that
%  is already bound to another namespace raises a permission error.

add_prefix(Prefix, NS) :-
    must_be(atom, Prefix),
    must_be(atom, NS),
    (   kb_prefix(Prefix, Old)
    ->  (   Old == NS
        ->  true
        ;   permission_error(redefine, prefix, Prefix)
        )
    ;   assertz(prefix_(Prefix, NS)),
        flag(kb_prefixes, G, G + 1)
    ).

%! added_prefixes(-List) is det.
%
%  The prefixes added by ontologies, as `prefix(Prefix, Namespace)` terms.

added_prefixes(List) :-
    findall(prefix(P, NS), prefix_(P, NS), List).

%! clear_prefixes is det.

clear_prefixes :-
    retractall(prefix_(_, _)),
    flag(kb_prefixes, G, G + 1).

%! prefix_generation(-Generation) is det.
%
%  A number that changes whenever a prefix is added or the prefixes are
%  cleared, so that what was expanded under them can be kept until then
%  (kb_prepared).

prefix_generation(G) :-
    get_flag(kb_prefixes, G).

%! xsd(?Local, ?IRI) is det.
%
%  IRI is the XSD datatype named Local.

xsd(Local, IRI) :- ns_iri(xsd, Local, IRI).

ns_iri(Prefix, Local, IRI) :-
    builtin_prefix(Prefix, NS),
    atom_concat(NS, Local, IRI).

%! expand_resource(+Term, -IRI) is det.
%
%  Expands `prefix:local` to the full IRI.  A plain atom is itself.
%  @error existence_error(prefix, P) for an unknown prefix.

expand_resource(Prefix:Local, IRI) :-
    !,
    must_be(atom, Prefix),
    (   atomic(Local)
    ->  true
    ;   type_error(local_name, Local)
    ),
    prefixed_iri(Prefix, Local, IRI).
expand_resource(IRI, IRI).

%  prefixed_iri(+Prefix, +Local, -IRI): a prefixed name's IRI.  The
%  lookup is kb_prefix/2 without its choice point: asks with prefixed
%  names paid about 1 µs more than with full IRIs (issue 21).

prefixed_iri(Prefix, Local, IRI) :-
    (   builtin_prefix(Prefix, NS)
    ->  true
    ;   prefix_(Prefix, NS)
    ->  true
    ;   existence_error(prefix, Prefix)
    ),
    atomic_list_concat([NS, Local], IRI).  % fails, not throws, when IRI is bound to a non-atom

%! expand_term_iris(+Term, -Expanded) is det.
%
%  Walks a query term: expands every `prefix:local` resource, normalises
%  typed literals and turns `holds(p(S,O))` into `holds(S,p,O)`.
%  Variables are left alone, so bindings are shared with the original.

expand_term_iris(T, E) :-
    (   compound(T)
    ->  expand_compound(T, E)
    ;   E = T
    ).

%  expand_compound(+Term, -Expanded): the compound cases, indexed on the
%  functor; atoms and variables are themselves without a clause each.

expand_compound(Lex^^Type0, Literal) :-
    !,
    expand_term_iris(Type0, Type),
    typed_literal(Lex, Type, Literal).
expand_compound(P:L, IRI) :-
    atom(P),
    atomic(L),
    !,
    prefixed_iri(P, L, IRI).
expand_compound(holds(Pred), holds(S, P, O)) :-
    nonvar(Pred),
    holds_term(Pred, P0, S0, O0),
    !,
    expand_resource(P0, P),
    expand_term_iris(S0, S),
    expand_term_iris(O0, O).
expand_compound(term(T), term(T)) :-
    !.
expand_compound(T, E) :-
    compound_name_arguments(T, Name, Args),
    maplist(expand_term_iris, Args, EArgs),
    compound_name_arguments(E, Name, EArgs).

holds_term(Prefix:Call, Prefix:Name, S, O) :-
    compound(Call),
    compound_name_arguments(Call, Name, [S, O]).
holds_term(Call, Name, S, O) :-
    compound(Call),
    Call \= _:_,
    compound_name_arguments(Call, Name, [S, O]).

%! typed_literal(+Lexical, +TypeIRI, -Literal) is det.

typed_literal(Lex, Type, Literal) :-
    must_be(atom, Type),
    (   var(Lex)
    ->  Literal = Lex^^Type
    ;   typed_literal_(Type, Lex, Literal)
    ->  true
    ;   type_error(Type, Lex)
    ).

typed_literal_(Type, Lex, V) :-
    xsd(integer, Type), !, lex_number(Lex, V), integer(V).
typed_literal_(Type, Lex, V) :-
    xsd(double, Type), !, lex_number(Lex, N), V is float(N).
typed_literal_(Type, Lex, V) :-
    xsd(string, Type), !, atom_string(Lex, V).
typed_literal_(Type, Lex, V^^Type) :-
    xsd(boolean, Type), !,
    (   memberchk(Lex-V, [true-true, false-false, '1'-true, '0'-false,
                          1-true, 0-false])
    ->  true
    ;   fail
    ).
typed_literal_(Type, Lex, N^^Type) :-
    numeric_type(Type), !, lex_number(Lex, N).
typed_literal_(Type, Lex, Atom^^Type) :-
    atomic(Lex),
    atom_string(Atom, Lex).

lex_number(Lex, N) :-
    number(Lex), !, N = Lex.
lex_number(Lex, N) :-
    atomic(Lex),
    catch(atom_number(Lex, N), _, fail).

numeric_type(Type) :-
    xsd_numeric(Local),
    xsd(Local, Type),
    !.

xsd_numeric(decimal). xsd_numeric(float). xsd_numeric(double).
xsd_numeric(integer). xsd_numeric(int). xsd_numeric(long).
xsd_numeric(short). xsd_numeric(byte). xsd_numeric(nonNegativeInteger).
xsd_numeric(positiveInteger). xsd_numeric(nonPositiveInteger).
xsd_numeric(negativeInteger). xsd_numeric(unsignedInt).
xsd_numeric(unsignedLong). xsd_numeric(unsignedShort).
xsd_numeric(unsignedByte).

%! numeric_literal(@Term) is semidet.
%
%  True for a number or a typed literal of a numeric XSD type.

numeric_literal(N) :-
    number(N), !.
numeric_literal(N^^_) :-
    number(N).

%! literal_value(+Literal, -Number) is semidet.
%
%  The numeric value of a numeric literal, so that `0`, `'0'^^xsd:int`
%  and `'0'^^xsd:unsignedInt` compare equal.

literal_value(N, N) :-
    number(N), !.
literal_value(N^^_, N) :-
    number(N).

%! same_value(+Value1, +Value2) is semidet.
%
%  The values are identical or numeric literals of equal value.

same_value(A, B) :-
    A == B,
    !.
same_value(A, B) :-
    literal_value(A, VA),
    literal_value(B, VB),
    VA =:= VB.

%! value_json(+Value, -JSON) is det.
%
%  The HTTP_API.md value encoding: IRIs as `{"@id": IRI}`, strings as
%  strings, numbers and booleans as themselves, other typed literals as
%  `{"@value": Lex, "@type": IRI}`, lists as arrays, anything else as
%  `{"term": Text}`.

value_json(V, json{term: Text}) :-
    var(V), !,
    term_string(V, Text).
value_json(V, json{'@id': V}) :-
    atom(V), !.
value_json(V, V) :-
    string(V), !.
value_json(V, J) :-
    float(V), !,
    (   V =:= inf
    ->  xsd(double, T), J = json{'@value': "INF", '@type': T}
    ;   V =:= -inf
    ->  xsd(double, T), J = json{'@value': "-INF", '@type': T}
    ;   V =\= V
    ->  xsd(double, T), J = json{'@value': "NaN", '@type': T}
    ;   J = V
    ).
value_json(V, V) :-
    integer(V), !.
value_json(B^^T, B) :-
    xsd(boolean, T), !.
value_json(L^^T, json{'@value': S, '@type': T}) :-
    atomic(L), !,
    format(string(S), "~w", [L]).
value_json(term(T), json{term: Text}) :-
    !,
    term_text(T, Text).
value_json(L, J) :-
    is_list(L), !,
    maplist(value_json, L, J).
value_json(T, json{term: Text}) :-
    term_text(T, Text).

term_text(T, Text) :-
    (   acyclic_term(T)
    ->  format(string(Text), "~q", [T])
    ;   Text = "<cyclic term>"
    ).

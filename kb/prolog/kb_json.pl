/*  TraceKB: writing replies as JSON text.
*/
:- module(kb_json,
          [ json_string/2             % +Value, -String
          ]).
:- use_module(library(http/json)).  % loads json:json_write_string/2 (C)
:- use_module(kb_terms).

/** <module> A lean JSON writer for replies

library(http/json)'s json_write_dict/3 handles layout, options and every
term shape; replies here are dicts, lists, strings, numbers and the atoms
true, false and null, written without layout.

Writing to a stream costs about 15 ns a character here, so a 10-solution
answer took 16 µs to write.  The reply is instead built as a list of
pieces joined by one atomics_to_string/2.  Its strings and atoms are
joined unescaped when none of them has a character JSON escapes (one
search of all of them together); otherwise each is escaped by
json_write_string/2 (C code of library(http/json)).

Query solutions are written straight from the bindings, without building
a dict per solution: `bindings(Pairs)` is the object of the bound
`Name=Value` pairs (values encoded by value_json/2), `rows(List)` the
array of such objects.
*/

%! json_string(+Value, -String) is det.

json_string(Value, String) :-
    value_pieces(Value, raw, Pieces, [], Texts, []),
    atomics_to_string(Texts, AllTexts),
    json_special_characters(Special),
    (   split_string(AllTexts, Special, "", [_])
    ->  atomics_to_string(Pieces, String)
    ;   value_pieces(Value, escaped, Escaped, [], _, []),
        atomics_to_string(Escaped, String)
    ).

%  json_special_characters(-Chars): what a JSON string escapes: the
%  quote, the backslash and the control characters (NUL last: anywhere
%  else split_string/4 ignores the separators after it).

json_special_characters("\"\\\x1\\x2\\x3\\x4\\x5\\x6\\x7\\x8\\x9\\xa\\xb\\xc\\xd\\xe\\xf\\x10\\x11\\x12\\x13\\x14\\x15\\x16\\x17\\x18\\x19\\x1a\\x1b\\x1c\\x1d\\x1e\\x1f\\x0\").

%  value_pieces(+Value, +Mode, -Pieces, ?Tail, -Texts, ?TextsTail)
%
%  Pieces of Value's JSON text; Texts are its strings and atoms, written
%  as they are in Mode `raw` and escaped in Mode `escaped`.

value_pieces(rows(Rows), Mode, ['['|P0], P, T0, T) :-
    !,
    list_pieces(Rows, row, Mode, P0, [']'|P], T0, T).
value_pieces(bindings(Pairs), Mode, ['{'|P0], P, T0, T) :-
    !,
    bindings_pieces(Pairs, '', Mode, P0, ['}'|P], T0, T).
value_pieces(json{'@id': IRI}, Mode, ['{"@id":'|P0], P, T0, T) :-
    !,
    text_pieces(IRI, Mode, P0, ['}'|P], T0, T).
value_pieces(V, Mode, ['{'|P0], P, T0, T) :-
    is_dict(V),
    !,
    dict_pairs(V, _, Pairs),
    list_pieces(Pairs, member, Mode, P0, ['}'|P], T0, T).
value_pieces(V, Mode, ['['|P0], P, T0, T) :-
    is_list(V),
    !,
    list_pieces(V, item, Mode, P0, [']'|P], T0, T).
value_pieces(V, Mode, P0, P, T0, T) :-
    string(V),
    !,
    text_pieces(V, Mode, P0, P, T0, T).
value_pieces(V, _, [V|P], P, T, T) :-
    number(V),
    !.
value_pieces(V, _, [V|P], P, T, T) :-
    literal_atom(V),
    !.
value_pieces(V, Mode, P0, P, T0, T) :-
    atom(V),
    !,
    text_pieces(V, Mode, P0, P, T0, T).
value_pieces(V, _, _, _, _, _) :-
    type_error(json_value, V).

literal_atom(true).
literal_atom(false).
literal_atom(null).

text_pieces(Text, raw, ['"', Text, '"'|P], P, [Text|T], T).
text_pieces(Text, escaped, [Escaped|P], P, T, T) :-
    with_output_to(string(Escaped), json:json_write_string(current_output, Text)).

%  list_pieces(+Elements, +Kind, +Mode, -Pieces, ?Tail, -Texts, ?TextsTail)
%
%  Elements separated by commas: the items of an array (Kind `item`),
%  the Key-Value pairs of a dict (`member`) or the solution objects of
%  an answer, each a list of bindings (`row`).

list_pieces([], _, _, P, P, T, T).
list_pieces([E|Es], Kind, Mode, P0, P, T0, T) :-
    element_pieces(Kind, E, Mode, P0, P1, T0, T1),
    (   Es == []
    ->  P1 = P,
        T1 = T
    ;   P1 = [','|P2],
        list_pieces(Es, Kind, Mode, P2, P, T1, T)
    ).

%  A row that binds one variable to an IRI, the commonest answer, is
%  written by one clause: a row costs about 75 ns an inference here.

element_pieces(item, V, Mode, P0, P, T0, T) :-
    value_pieces(V, Mode, P0, P, T0, T).
element_pieces(member, Key-V, Mode, P0, P, T0, T) :-
    text_pieces(Key, Mode, P0, [':'|P1], T0, T1),
    value_pieces(V, Mode, P1, P, T1, T).
element_pieces(row, [Name=IRI], raw, ['{"', Name, '":{"@id":"', IRI, '"}}'|P], P, [IRI|T], T) :-
    atom(IRI),
    !.
element_pieces(row, Row, Mode, ['{'|P0], P, T0, T) :-
    bindings_pieces(Row, '', Mode, P0, ['}'|P], T0, T).

%  bindings_pieces(+Bindings, +Separator, +Mode, -Pieces, ?Tail, -Texts, ?TextsTail)
%
%  The members of the bound Name=Value bindings, Separator before the
%  first.  Names are Prolog variable names, which JSON never escapes, so
%  they are not among the texts to search.  Values are the query's
%  values; an IRI atom, the common case, is written here.

bindings_pieces([], _, _, P, P, T, T).
bindings_pieces([Name=V|Bs], Separator, Mode, P0, P, T0, T) :-
    (   var(V)
    ->  bindings_pieces(Bs, Separator, Mode, P0, P, T0, T)
    ;   P0 = [Separator, '"', Name, '":'|P1],
        binding_value_pieces(V, Mode, P1, P2, T0, T1),
        bindings_pieces(Bs, ',', Mode, P2, P, T1, T)
    ).

binding_value_pieces(IRI, Mode, ['{"@id":'|P0], P, T0, T) :-
    atom(IRI),
    !,
    text_pieces(IRI, Mode, P0, ['}'|P], T0, T).
binding_value_pieces(V, Mode, P0, P, T0, T) :-
    value_json(V, J),
    value_pieces(J, Mode, P0, P, T0, T).

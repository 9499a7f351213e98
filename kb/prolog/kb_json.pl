/*  TraceKB: writing replies as JSON text.
*/
:- module(kb_json,
          [ json_string/2             % +Value, -String
          ]).
:- use_module(library(http/json)).  % loads json:json_write_string/2 (C)

/** <module> A lean JSON writer for replies

library(http/json)'s json_write_dict/3 handles layout, options and every
term shape; replies here are dicts, lists, strings, numbers and the atoms
true, false and null, written without layout.  Writing them directly takes
a third of the time of a 10-solution answer less; IRI values, the most
common object, have a clause of their own.  Strings and atoms are
escaped by json_write_string/2 (C code of library(http/json)).
*/

%! json_string(+Value, -String) is det.

json_string(Value, String) :-
    with_output_to(string(String),
                   ( current_output(Out),
                     write_value(Value, Out) )).

write_value(json{'@id': IRI}, Out) :-
    !,
    write(Out, '{"@id":'),
    json:json_write_string(Out, IRI),
    put_char(Out, '}').
write_value(V, Out) :-
    is_dict(V),
    !,
    dict_pairs(V, _, Pairs),
    put_char(Out, '{'),
    write_pairs(Pairs, Out),
    put_char(Out, '}').
write_value(V, Out) :-
    is_list(V),
    !,
    put_char(Out, '['),
    write_items(V, Out),
    put_char(Out, ']').
write_value(V, Out) :-
    string(V),
    !,
    json:json_write_string(Out, V).
write_value(V, Out) :-
    number(V),
    !,
    write(Out, V).
write_value(V, Out) :-
    literal_atom(V),
    !,
    write(Out, V).
write_value(V, Out) :-
    atom(V),
    !,
    json:json_write_string(Out, V).
write_value(V, _) :-
    type_error(json_value, V).

literal_atom(true).
literal_atom(false).
literal_atom(null).

write_pairs([], _).
write_pairs([K-V|T], Out) :-
    json:json_write_string(Out, K),
    put_char(Out, ':'),
    write_value(V, Out),
    (   T == []
    ->  true
    ;   put_char(Out, ','),
        write_pairs(T, Out)
    ).

write_items([], _).
write_items([V|T], Out) :-
    write_value(V, Out),
    (   T == []
    ->  true
    ;   put_char(Out, ','),
        write_items(T, Out)
    ).

; RPL highlighting for tree-sitter editors (Helix, Neovim, Zed).
; The capture names follow the common tree-sitter conventions; what each
; RPL construct gets is listed in docs/editors.md.

(line_comment) @comment
(block_comment) @comment

(string) @string
(escape_sequence) @string.escape
(placeholder) @string.special

(integer) @constant.numeric.integer
(float) @constant.numeric.float
(duration) @constant.numeric.duration
(time_of_day) @constant.numeric.time
(boolean) @constant.builtin.boolean

; The agent's parts: @events, $behaviours, # rules.
(event_name) @label
(event_ref) @label
(behaviour_name) @type
(rule "#" @attribute)
(relation ["<" ">" ">>"] @attribute)

(function_declaration name: (identifier) @function)
(extern_declaration name: (identifier) @function)
(call function: (identifier) @function.call)
(method_call method: (identifier) @function.method)
(type_name) @type.builtin
(type_declaration name: (identifier) @type)
(enum_declaration name: (identifier) @type)
(record type: (identifier) @type)
(variant enum: (identifier) @type variant: (identifier) @constant)
(parameter name: (identifier) @variable.parameter)
(field_expression field: (identifier) @variable.other.member)
(field_init name: (identifier) @variable.other.member)

[
  "if" "else" "while" "loop" "for" "in" "break" "continue" "return" "match"
  "when" "or" "wait" "until" "every" "at" "within" "from"
] @keyword.control

[
  "join" "suspend" "resume" "quit" "restart" "emit" "fire" "uses" "on"
] @keyword.operator

[
  "sensor" "extern" "async" "fn" "resource" "var" "const" "let" "type" "enum" "import"
] @keyword.storage

["=" "+=" "-=" "*=" "/=" "==" "!=" "<" "<=" ">" ">=" "+" "-" "*" "/" "%" "!" "&&" "||" "->" "=>" ".." "::"] @operator
["(" ")" "{" "}" "[" "]"] @punctuation.bracket
["," ";" ":" "." "|"] @punctuation.delimiter

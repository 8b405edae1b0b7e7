//! The LuaLS stubs of the API (`scripts/types/armlab.lua`) read as data: the tables, each
//! function with its description, parameters and returns, the classes and aliases. The one
//! source both the linter's standard library (`lint_std`) and the API reference (`api_doc`)
//! are made from, so that neither can say something the stubs do not.

use std::fmt;

/// The stubs, in file order.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Stubs {
    /// The file's opening `--` comment (the API's contract), a line each.
    pub preamble: Vec<String>,
    /// Tables, functions, classes and aliases as the file declares them.
    pub items: Vec<Item>,
}

/// One declaration of the stubs.
#[derive(Clone, Debug, PartialEq)]
pub enum Item {
    /// `name = {}`: a global table, with its description.
    Table { name: String, doc: String },
    /// `function table.name(…) end`.
    Function(StubFn),
    /// `---@class Name` and its `---@field`s.
    Class(Class),
    /// `---@alias Name type`.
    Alias {
        name: String,
        ty: String,
        doc: String,
    },
}

/// A function of a table.
#[derive(Clone, Debug, PartialEq)]
pub struct StubFn {
    /// `table.name`.
    pub path: String,
    /// What it does (Markdown, examples in ```lua fences included).
    pub doc: String,
    /// Its parameters, in order.
    pub params: Vec<Param>,
    /// What it returns, in order.
    pub returns: Vec<Return>,
    /// The stubs' line of its `function` (1-based).
    pub line: usize,
}

/// A parameter.
#[derive(Clone, Debug, PartialEq)]
pub struct Param {
    /// Its name (`...` for the rest).
    pub name: String,
    /// Its LuaLS type.
    pub ty: String,
    /// What it is (units), possibly empty.
    pub desc: String,
    /// May be left out (`name?`, or a type that admits nil).
    pub optional: bool,
}

impl Param {
    /// The `...` of a variadic function.
    pub fn is_rest(&self) -> bool {
        self.name == "..."
    }
}

/// A returned value.
#[derive(Clone, Debug, PartialEq)]
pub struct Return {
    /// Its LuaLS type.
    pub ty: String,
    /// Its name, possibly empty.
    pub name: String,
    /// What it is, possibly empty.
    pub desc: String,
}

/// A class: the fields of a table the API takes or gives.
#[derive(Clone, Debug, PartialEq)]
pub struct Class {
    /// Its name.
    pub name: String,
    /// What it is.
    pub doc: String,
    /// Its fields, in order.
    pub fields: Vec<Param>,
}

/// A line of the stubs that does not read as a declaration.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[error("scripts/types/armlab.lua:{line}: {message}")]
pub struct StubError {
    /// The line (1-based).
    pub line: usize,
    /// What is wrong and what to write instead.
    pub message: String,
}

/// The `---` lines gathered before a declaration.
#[derive(Default)]
struct Block {
    doc: Vec<String>,
    params: Vec<Param>,
    returns: Vec<Return>,
    class: Option<Class>,
    alias: Option<(String, String)>,
}

impl Block {
    fn doc(&self) -> String {
        self.doc.join("\n").trim().to_string()
    }
}

impl Stubs {
    /// Reads the stubs' text.
    pub fn parse(text: &str) -> Result<Stubs, StubError> {
        let mut out = Stubs::default();
        let mut block = Block::default();
        let mut opening = true;
        for (i, raw) in text.lines().enumerate() {
            let line = raw.trim_end();
            let at = i + 1;
            if let Some(tag) = line.strip_prefix("---@") {
                opening &= tag.starts_with("meta");
                tag_line(&mut block, tag, at)?;
            } else if let Some(doc) = line.strip_prefix("---") {
                opening = false;
                if let Some(class) = &mut block.class {
                    class.doc.push_str(&format!("\n{doc}"));
                } else {
                    block.doc.push(doc.to_string());
                }
            } else if let Some(comment) = line.strip_prefix("--") {
                if opening {
                    out.preamble.push(comment.trim().to_string());
                }
            } else if let Some(rest) = line.strip_prefix("function ") {
                opening = false;
                out.items
                    .push(Item::Function(function(&mut block, rest, at)?));
            } else if let Some(name) = line.strip_suffix(" = {}") {
                opening = false;
                finish(&mut out, &mut block);
                out.items.push(Item::Table {
                    name: name.trim().to_string(),
                    doc: block.doc(),
                });
                block = Block::default();
            } else if line.trim().is_empty() {
                finish(&mut out, &mut block);
                block = Block::default();
            } else {
                return Err(StubError {
                    line: at,
                    message: format!(
                        "`{line}` is not a stub declaration (`---` comment, `name = {{}}` or `function t.f(…) end`)"
                    ),
                });
            }
        }
        finish(&mut out, &mut block);
        Ok(out)
    }

    /// The functions, in file order.
    pub fn functions(&self) -> impl Iterator<Item = &StubFn> {
        self.items.iter().filter_map(|i| match i {
            Item::Function(f) => Some(f),
            _ => None,
        })
    }

    /// The function at `path` (`arm.move_j`), if the stubs declare it.
    pub fn function(&self, path: &str) -> Option<&StubFn> {
        self.functions().find(|f| f.path == path)
    }
}

/// A `---@…` line (without the `---@`) into the block.
fn tag_line(block: &mut Block, tag: &str, at: usize) -> Result<(), StubError> {
    let (name, rest) = tag.split_once(' ').unwrap_or((tag, ""));
    let bad = |what: &str| StubError {
        line: at,
        message: format!("`---@{tag}`: {what}"),
    };
    match name {
        "meta" => {}
        "param" | "field" => {
            let (pname, ty, desc) =
                split_typed(rest).ok_or_else(|| bad("needs a name and a type"))?;
            let optional = pname.ends_with('?') || pname == "..." || admits_nil(&ty);
            let p = Param {
                name: pname.trim_end_matches('?').to_string(),
                ty,
                desc,
                optional,
            };
            if name == "param" {
                block.params.push(p);
            } else {
                block
                    .class
                    .as_mut()
                    .ok_or_else(|| bad("a field outside a ---@class"))?
                    .fields
                    .push(p);
            }
        }
        "return" => {
            let (ty, rest) = split_type(rest).ok_or_else(|| bad("needs a type"))?;
            let (rname, desc) = rest.split_once(' ').unwrap_or((rest, ""));
            block.returns.push(Return {
                ty,
                name: rname.to_string(),
                desc: desc.trim().to_string(),
            });
        }
        "class" => {
            block.class = Some(Class {
                name: rest.trim().to_string(),
                doc: block.doc(),
                fields: Vec::new(),
            });
        }
        "alias" => {
            let (aname, ty) = rest
                .split_once(' ')
                .ok_or_else(|| bad("needs a name and a type"))?;
            block.alias = Some((aname.to_string(), ty.trim().to_string()));
        }
        _ => return Err(bad("an annotation the reference does not know")),
    }
    Ok(())
}

/// A block ended without a declaration: its class or alias, if it had one.
fn finish(out: &mut Stubs, block: &mut Block) {
    if let Some(class) = block.class.take() {
        out.items.push(Item::Class(class));
    } else if let Some((name, ty)) = block.alias.take() {
        out.items.push(Item::Alias {
            name,
            ty,
            doc: block.doc(),
        });
    }
}

/// `function t.f(a, b) end` (without `function `) with the block before it.
fn function(block: &mut Block, rest: &str, at: usize) -> Result<StubFn, StubError> {
    let bad = |what: String| StubError {
        line: at,
        message: what,
    };
    let (Some(open), Some(close)) = (rest.find('('), rest.find(')')) else {
        return Err(bad(format!(
            "`function {rest}`: write `function t.f(a, b) end`"
        )));
    };
    let path = rest[..open].trim().to_string();
    let names: Vec<&str> = rest[open + 1..close]
        .split(',')
        .map(str::trim)
        .filter(|p| !p.is_empty())
        .collect();
    let mut params = Vec::new();
    for n in &names {
        let p = match block.params.iter().find(|p| p.name == *n) {
            Some(p) => p.clone(),
            None if *n == "..." => Param {
                name: "...".into(),
                ty: "any".into(),
                desc: String::new(),
                optional: true,
            },
            None => {
                return Err(bad(format!(
                    "{path}: parameter `{n}` has no ---@param line"
                )));
            }
        };
        params.push(p);
    }
    if let Some(extra) = block
        .params
        .iter()
        .find(|p| !names.contains(&p.name.as_str()))
    {
        return Err(bad(format!(
            "{path}: ---@param {} names no parameter of the function",
            extra.name
        )));
    }
    let f = StubFn {
        path,
        doc: block.doc(),
        params,
        returns: std::mem::take(&mut block.returns),
        line: at,
    };
    *block = Block::default();
    Ok(f)
}

/// `name type description` → its three parts (the type may hold spaces inside `{…}`).
fn split_typed(s: &str) -> Option<(String, String, String)> {
    let (name, rest) = s.trim().split_once(' ')?;
    let (ty, desc) = split_type(rest)?;
    Some((name.to_string(), ty, desc.to_string()))
}

/// A LuaLS type at the start of `s` (balanced `{}`, `()`, `<>`, `[]`, strings kept whole) and
/// the rest of `s`.
fn split_type(s: &str) -> Option<(String, &str)> {
    let s = s.trim_start();
    let mut depth = 0i32;
    let mut quote = None;
    for (i, c) in s.char_indices() {
        match (quote, c) {
            (Some(q), c) if c == q => quote = None,
            (Some(_), _) => {}
            (None, '"' | '\'') => quote = Some(c),
            (None, '{' | '(' | '<' | '[') => depth += 1,
            (None, '}' | ')' | '>' | ']') => depth -= 1,
            (None, c) if c.is_whitespace() && depth == 0 => {
                return Some((s[..i].to_string(), s[i..].trim()));
            }
            _ => {}
        }
    }
    (!s.is_empty()).then(|| (s.to_string(), ""))
}

/// Whether a LuaLS type admits nil (`T|nil`, `T?`).
fn admits_nil(ty: &str) -> bool {
    ty.ends_with("|nil") || ty.ends_with('?') || ty.contains("|nil|") || ty.starts_with("nil|")
}

impl fmt::Display for Param {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "{}{}",
            self.name,
            if self.optional && !self.is_rest() {
                "?"
            } else {
                ""
            }
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn functions_classes_and_aliases_are_read() {
        let text = "---@meta armlab\n-- Units: mm.\n\n---@alias Kind \"a\"|\"b\"\n\n---A pose.\n---@class Pose\n---@field x number mm\n---@field yaw? number rad\n\nkin = {}\n\n---FK.\n---@param q number[] rad\n---@param opts? {flange?: boolean, method?: \"dh\"|\"pox\"} how\n---@return Pose pose\nfunction kin.fk(q, opts) end\n\n---Logs.\n---@param ... any\nfunction log.info(...) end\n";
        let s = Stubs::parse(text).unwrap();
        assert_eq!(s.preamble, vec!["Units: mm."]);
        let fk = s.function("kin.fk").unwrap();
        assert_eq!(fk.doc, "FK.");
        assert_eq!(fk.params[0].ty, "number[]");
        assert_eq!(fk.params[0].desc, "rad");
        assert!(!fk.params[0].optional && fk.params[1].optional);
        assert_eq!(
            fk.params[1].ty,
            "{flange?: boolean, method?: \"dh\"|\"pox\"}"
        );
        assert_eq!(fk.params[1].desc, "how");
        assert_eq!(fk.returns[0].name, "pose");
        assert_eq!(fk.line, 17);
        let info = s.function("log.info").unwrap();
        assert!(info.params[0].is_rest() && info.params[0].optional);
        let class = s.items.iter().find_map(|i| match i {
            Item::Class(c) => Some(c),
            _ => None,
        });
        let class = class.unwrap();
        assert_eq!(class.name, "Pose");
        assert_eq!(class.doc, "A pose.");
        assert_eq!(class.fields.len(), 2);
        assert!(class.fields[1].optional);
        assert!(
            s.items
                .iter()
                .any(|i| matches!(i, Item::Alias { name, .. } if name == "Kind"))
        );
        assert!(
            s.items
                .iter()
                .any(|i| matches!(i, Item::Table { name, .. } if name == "kin"))
        );
    }

    #[test]
    fn a_parameter_without_its_line_or_a_stray_line_is_an_error_with_its_line() {
        let e = Stubs::parse("t = {}\n\n---@param a number\nfunction t.f(a, b) end\n").unwrap_err();
        assert_eq!(e.line, 4);
        assert!(e.message.contains("`b` has no ---@param"), "{e}");
        let e = Stubs::parse("---@param a number\n---@param c number\nfunction t.f(a) end\n")
            .unwrap_err();
        assert!(e.message.contains("names no parameter"), "{e}");
        let e = Stubs::parse("t = {}\nlocal x = 1\n").unwrap_err();
        assert_eq!(e.line, 2);
        let e = Stubs::parse("---@frobnicate x\n").unwrap_err();
        assert!(e.message.contains("does not know"), "{e}");
    }

    #[test]
    fn the_stock_stubs_read() {
        let text = include_str!("../../scripts/types/armlab.lua");
        let s = Stubs::parse(text).unwrap();
        assert!(s.functions().count() > 70);
    }
}

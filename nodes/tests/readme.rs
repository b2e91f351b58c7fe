//! The README's parameter tables are the declarations' own: made from them, never typed.
//! `UPDATE_README=1 cargo test -p maddpg_nodes --test readme` rewrites the section.

use std::path::Path;

const BEGIN: &str = "<!-- parameters: made by maddpg_nodes::reference; UPDATE_README=1 cargo test -p maddpg_nodes --test readme -->\n";
const END: &str = "<!-- parameters end -->";

#[test]
fn the_readme_parameter_tables_are_the_declarations() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../README.md");
    let readme = std::fs::read_to_string(&path).expect("README.md is readable");
    let (Some(start), Some(end)) = (readme.find(BEGIN), readme.find(END)) else {
        panic!("README.md lacks the parameter section markers ({BEGIN:?} ... {END:?})");
    };
    let current = &readme[start + BEGIN.len()..end];
    let made = format!("\n{}\n", maddpg_nodes::reference::parameter_reference());
    if current == made {
        return;
    }
    if std::env::var_os("UPDATE_README").is_some() {
        let updated = format!("{}{made}{}", &readme[..start + BEGIN.len()], &readme[end..]);
        std::fs::write(&path, updated).expect("README.md is writable");
        return;
    }
    panic!(
        "README.md's parameter tables are not the declarations' any more; run \
         `UPDATE_README=1 cargo test -p maddpg_nodes --test readme` and commit README.md"
    );
}

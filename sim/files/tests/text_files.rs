//! Audit 9: `text::read_text_file`, the reader of every JSON and TOML file
//! of the std tools, drops a UTF-8 byte-order mark. Before, a configs file
//! saved "with BOM" was refused by `dsguard eval` as "expected value at
//! line 1 column 1" while the same bytes loaded as URDF or TOML.

use dsguard_files::text::read_text_file;

fn scratch(name: &str, bytes: &[u8]) -> std::path::PathBuf {
    let p = std::env::temp_dir().join(format!("dsguard_text_{name}_{}", std::process::id()));
    std::fs::write(&p, bytes).unwrap();
    p
}

#[test]
fn a_byte_order_mark_is_dropped_and_nothing_else() {
    let body = "{\"configs\": []}\r\n";
    let with = scratch("bom", format!("\u{feff}{body}").as_bytes());
    assert_eq!(read_text_file(&with, 1 << 10).unwrap(), body);
    let without = scratch("plain", body.as_bytes());
    assert_eq!(read_text_file(&without, 1 << 10).unwrap(), body);
    // Only a leading mark is dropped; one inside the text stays.
    let inside = scratch("inside", "a\u{feff}b".as_bytes());
    assert_eq!(read_text_file(&inside, 1 << 10).unwrap(), "a\u{feff}b");
    // A file of the mark alone is empty text.
    let only = scratch("only", "\u{feff}".as_bytes());
    assert_eq!(read_text_file(&only, 1 << 10).unwrap(), "");
    // The size bound still counts the file's bytes.
    let long = scratch("long", format!("\u{feff}{}", "x".repeat(10)).as_bytes());
    let e = read_text_file(&long, 12).unwrap_err();
    assert!(e.contains("longer than 12 bytes"), "{e}");
}

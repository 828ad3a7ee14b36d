use gvs_core::Model;
const BASE: &str = include_str!("../../../python/rdsr/robots/tendon_3.toml");
#[test]
fn show() {
    let cases = [
        BASE.replacen("length = 0.2\n", "", 1),
        BASE.replacen("length = 0.2\n", "length = 0.2\nlenght = 1\n", 1),
        BASE.replacen("name = \"tendon_3\"", "name = \"tendon_3\"\ngravty = 1", 1),
        BASE.replacen("mass_per_length = 0.5399612373357457", "", 1),
        BASE.replacen("GJ = 0.012783173232380344, ", "", 1),
        BASE.replacen("length = 0.2\n", "length = \"x\"\n", 1),
        BASE.replacen("at = \"tip\"", "at = \"middle\"", 1),
        BASE.replacen("at = \"tip\"", "at = 0.5", 1),
        BASE.replacen("at = \"tip\"", "at = true", 1),
        BASE.replacen("intervals = 10", "intervals = 100000000000", 1),
        BASE.replacen("radius = 0.01\n", "radius = 0.5\n", 1),
        BASE.replacen("name = \"tendon1\"", "name = \"segment\"", 1),
        BASE.replacen("name = \"S1\"", "name = \"\"", 1),
        BASE.replacen("gravity = [9.81, 0.0, 0.0]", "gravity = [9.81, 0.0]", 1),
        "links = 3".to_string(),
        "[[links]\n".to_string(),
        format!("{BASE}\n[[masses]]\nat = 0.1\nmass = -1\n"),
        format!("{BASE}\n[[actuators]]\nname = \"x\"\ncontrol = \"force\"\nradius = 0.01\nangle_deg = 0\nend = 0.2\nhelix_turns_per_m = nan\n"),
        format!("{BASE}\n[[actuators]]\nname = \"x\"\ncontrol = \"force\"\nradius = 0.01\nangle_deg = 0\nend = 0.2\nrod = {{ youngs_modulus = 1e9, radius = 0.02 }}\n"),
    ];
    for (i, c) in cases.iter().enumerate() {
        match Model::from_toml_str(c) {
            Ok(m) => eprintln!("{i}: OK n_dof {} len {}", m.n_dof, m.length),
            Err(e) => eprintln!("{i}: {e:?}"),
        }
    }
}

//! Bounded-iteration fuzzing that runs in CI: seeded mutations of valid schema texts and CDR
//! messages through the same entry points as the cargo-fuzz targets in bags/fuzz.

use bags::{builtin_type, encode, fuzzing, Message};
use serde_json::json;

/// xorshift64*: deterministic, so a failure reproduces.
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        self.0.wrapping_mul(0x2545_f491_4f6c_dd1d)
    }
    fn below(&mut self, n: usize) -> usize {
        (self.next() % n.max(1) as u64) as usize
    }
}

fn mutate(rng: &mut Rng, seed: &[u8], alphabet: &[u8]) -> Vec<u8> {
    let mut data = seed.to_vec();
    for _ in 0..1 + rng.below(4) {
        match rng.below(5) {
            0 if !data.is_empty() => {
                let i = rng.below(data.len());
                data[i] ^= 1 << rng.below(8);
            }
            1 if !data.is_empty() => data.truncate(rng.below(data.len())),
            2 => {
                let i = rng.below(data.len() + 1);
                data.insert(i, alphabet[rng.below(alphabet.len())]);
            }
            3 if !data.is_empty() => {
                let i = rng.below(data.len());
                data[i] = alphabet[rng.below(alphabet.len())];
            }
            _ if data.len() > 4 => {
                let i = rng.below(data.len() - 4);
                data[i..i + 4].copy_from_slice(&(rng.next() as u32).to_le_bytes());
            }
            _ => {}
        }
    }
    data
}

const SCHEMAS: &[&str] = &[
    "int32 a\nstring<=5 b \"x\"\nfloat64[3] c\nuint8 K=3\n",
    "std_msgs/Header header\nPoint[<=2] pts\n=====\nMSG: geo/Point\nfloat64 x\nwstring w\n",
    "int64 a\n---\nint64 b\n",
    "string S='a#b'\nbool[] flags\nbyte[<=9] raw 0\n",
];

#[test]
fn schema_parser_survives_mutations() {
    let mut rng = Rng(0x5eed_0001);
    let alphabet = b"=[]<>:/#'\"- \n\tabcXY019_.MSG";
    for i in 0..4000 {
        let seed = SCHEMAS[i % SCHEMAS.len()].as_bytes();
        fuzzing::schema(&mutate(&mut rng, seed, alphabet));
    }
}

#[test]
fn idl_parser_survives_mutations() {
    let mut rng = Rng(0x5eed_0003);
    let seeds = [
        "module fuzz { module msg { module Root_Constants { const octet K = 7; const string S = \"a\"; };\n\
         typedef double double__3[3];\n\
         struct Root { @default (value=\"(1.0, 2.0, 3.0)\") double__3 xyz; sequence<string<4>, 2> names;\n\
         @default (value=TRUE) boolean flag; fuzz::msg::Part part; }; struct Part { int64 v; }; }; };"
            .to_string(),
        std::fs::read_to_string(
            std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("testdata/idl/test_msgs/msg/Arrays.idl"),
        )
        .unwrap()
        .replace("test_msgs", "fuzz")
        .replace("Arrays", "Root"),
    ];
    let alphabet = b"{}<>[]();:,=@\"'/*# \nmodulestructypedefsequence0129_-";
    for i in 0..3000 {
        fuzzing::idl(&mutate(
            &mut rng,
            seeds[i % seeds.len()].as_bytes(),
            alphabet,
        ));
    }
}

#[test]
fn cdr_decoder_survives_mutations() {
    let mut rng = Rng(0x5eed_0002);
    let seeds: Vec<Vec<u8>> = ["sensor_msgs/msg/JointState", "nav_msgs/msg/Odometry", "rcl_interfaces/msg/ParameterEvent"]
        .iter()
        .enumerate()
        .map(|(pick, name)| {
            let ty = builtin_type(name).unwrap();
            let content = match pick {
                0 => json!({"header": {"frame_id": "base"}, "name": ["a", "bc"], "position": [1.0, 2.0], "effort": [0.5]}),
                1 => json!({"child_frame_id": "x", "pose": {"covariance": vec![1.5; 36]}}),
                _ => json!({"node": "/n", "new_parameters": [{"name": "p", "value": {"type": 4, "string_array_value": ["s", ""]}}]}),
            };
            let mut bytes = vec![pick as u8];
            bytes.extend(encode(&Message::from_json(&ty, &content).unwrap(), pick == 2).unwrap());
            bytes
        })
        .collect();
    let alphabet = [0u8, 1, 2, 3, 4, 0x7f, 0x80, 0xff];
    for i in 0..6000 {
        fuzzing::cdr(&mutate(&mut rng, &seeds[i % seeds.len()], &alphabet));
    }
}

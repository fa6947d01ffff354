//! The field attributes `#[derive(State)]` reads: `#[angle]`.

use syn::{Attribute, Error, Meta};

/// What the attributes of one field say.
#[derive(Default)]
pub struct FieldAttrs<'a> {
    /// The `#[angle]` attribute, if present: the field is a wrapped angle.
    pub angle: Option<&'a Attribute>,
}

/// Reads the attributes of a field, ignoring those of other derives. Bad
/// attribute syntax goes into `errors`; parsing carries on with what was
/// understood, so that other mistakes are reported in the same pass.
pub fn field_attrs<'a>(attrs: &'a [Attribute], errors: &mut Vec<Error>) -> FieldAttrs<'a> {
    let mut out = FieldAttrs::default();
    for attr in attrs {
        if !attr.path().is_ident("angle") {
            continue;
        }
        match &attr.meta {
            Meta::Path(_) => {}
            Meta::List(list) => errors.push(Error::new_spanned(
                list,
                "`#[angle]` takes no arguments: write `#[angle]` on a field of the scalar type",
            )),
            Meta::NameValue(nv) => errors.push(Error::new_spanned(
                nv,
                "`#[angle]` takes no value: write `#[angle]` on a field of the scalar type",
            )),
        }
        if out.angle.is_some() {
            errors.push(Error::new_spanned(attr, "duplicate `#[angle]` attribute"));
        } else {
            out.angle = Some(attr);
        }
    }
    out
}
